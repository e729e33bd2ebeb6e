"""Top-down pictures of a navmap: free space by island, obstacles, a scale bar; optional paths on top."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar  # noqa: E402

from astarnav_core.atomic import atomic_file  # noqa: E402

from .navmap import NavMap, spread_free_cells  # noqa: E402

# 0 unknown/outside, 1 obstacle, 2 free (other islands), 3 free (largest island)
CMAP = ListedColormap(["#f4f4f4", "#3b3b3b", "#f6c177", "#7fb3d5"])


def navmap_image(nav: NavMap) -> np.ndarray:
    """Category image (ny, nx) for imshow with origin='lower'."""
    img = np.zeros(nav.shape, dtype=np.int8)
    img[nav.obstacles] = 1
    img[nav.free] = 2
    img[nav.islands == nav.largest_island] = 3
    return img.T


def draw_navmap(ax, nav: NavMap, title: str | None = None) -> None:
    """Draw a navmap in world coordinates on ``ax`` with a 1 m scale bar."""
    x0, y0 = nav.origin
    x1, y1 = nav.origin + np.array(nav.shape) * nav.resolution
    ax.imshow(
        navmap_image(nav), origin="lower", extent=(x0, x1, y0, y1), cmap=CMAP, vmin=0, vmax=3, interpolation="nearest"
    )
    ax.add_artist(AnchoredSizeBar(ax.transData, 1.0, "1 m", "lower right", pad=0.4, frameon=True, size_vertical=0.05))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=9)


def save_topdown(
    nav: NavMap,
    out: Path,
    title: str | None = None,
    paths: list[np.ndarray] | None = None,
    points: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write a top-down PNG of ``nav`` (with optional xy paths and labelled points) atomically."""
    fig, ax = plt.subplots(figsize=(6, 6), dpi=110)
    draw_navmap(ax, nav, title)
    for p in paths or []:
        ax.plot(p[:, 0], p[:, 1], lw=1.2)
    for label, xy in (points or {}).items():
        xy = np.atleast_2d(xy)
        ax.scatter(xy[:, 0], xy[:, 1], s=18, label=label, zorder=3)
    if points:
        ax.legend(loc="upper right", fontsize=7)
    handles = [plt.Rectangle((0, 0), 1, 1, color=CMAP(i)) for i in (1, 3, 2)]
    ax.legend(
        handles,
        ["obstacle", "free (largest island)", "free (other islands)"],
        loc="upper left",
        fontsize=7,
        framealpha=0.8,
    )
    fig.tight_layout()
    out = Path(out)
    with atomic_file(out) as fh:
        fig.savefig(fh, format="png")
    plt.close(fig)
    return out


def open_heading(nav: NavMap, xy: np.ndarray, headings: int = 36, reach: float = 10.0) -> float:
    """The yaw (rad) of the longest free ray from ``xy`` over the navmap, among ``headings`` evenly spaced: a
    view that looks into the room rather than at the nearest wall."""
    yaws = np.arange(headings) * (2 * np.pi / headings)
    steps = np.arange(1, int(reach / nav.resolution) + 1) * nav.resolution
    rays = np.stack([np.cos(yaws), np.sin(yaws)], axis=1)
    points = np.asarray(xy)[None, None, :] + steps[None, :, None] * rays[:, None, :]
    free = nav.is_free(points.reshape(-1, 2)).reshape(headings, len(steps))
    length = np.where(free.all(axis=1), len(steps), np.argmin(free, axis=1))
    return float(yaws[int(np.argmax(length))])


def save_views(
    bundle, out: Path, n: int = 4, size: int = 128, seed: int = 0, look_at: np.ndarray | None = None
) -> Path:
    """A strip of RGB (top) and depth (bottom) views from ``n`` spread-out free points of a bundle, each looking
    along its longest free ray (``open_heading``) or, given ``look_at`` (world xy), towards that point."""
    from .sapien_scene import MAX_DEPTH, BundleViewer

    nav = bundle.navmap
    picks = spread_free_cells(nav, n, seed)  # views from different parts of the home
    viewer = BundleViewer(bundle, size, size)
    fig, axes = plt.subplots(2, n, figsize=(2.2 * n, 4.6), dpi=110, squeeze=False)
    for k, ij in enumerate(picks):
        xy = nav.cell_to_world(ij)
        if look_at is not None:
            yaw = float(np.arctan2(*(np.asarray(look_at) - xy)[::-1]))
        else:
            yaw = open_heading(nav, xy)
        frame = viewer.view(xy, yaw)
        axes[0, k].imshow(frame.rgb)
        axes[0, k].set_title(f"({xy[0]:.1f}, {xy[1]:.1f}) {np.rad2deg(yaw):.0f} deg", fontsize=7)
        axes[1, k].imshow(frame.depth[..., 0], cmap="viridis", vmin=0, vmax=MAX_DEPTH)
        for ax in axes[:, k]:
            ax.set_axis_off()
    fig.suptitle(f"{bundle.name}: RGB and depth (0-{MAX_DEPTH:g} m) at 1.25 m", fontsize=9)
    fig.tight_layout()
    with atomic_file(Path(out)) as fh:
        fig.savefig(fh, format="png")
    plt.close(fig)
    return Path(out)
