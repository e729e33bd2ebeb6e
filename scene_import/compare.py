"""How close one bundle is to another (a scanned twin against its original): free cells, and RGB views at the
same poses."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bundle import SceneBundle
from .navmap import spread_free_cells
from .sapien_scene import CAMERA_HEIGHT, BundleViewer


@dataclass
class ViewComparison:
    """Views of the reference and of each other bundle from the same poses, and their RGB errors."""

    poses: list[tuple[np.ndarray, float]]
    reference: list[np.ndarray]  # uint8 (H, W, 3) per pose
    others: dict[str, list[np.ndarray]]

    def mae(self, name: str) -> float:
        """Mean absolute error per pixel and channel (0-255) of ``name``'s views against the reference's."""
        diffs = [np.abs(a.astype(np.float64) - b) for a, b in zip(self.reference, self.others[name], strict=True)]
        return float(np.mean(diffs))


def free_cell_agreement(reference: SceneBundle, other: SceneBundle) -> float:
    """Share of the reference's free cells (their centres) that are free in ``other`` too (a twin against its
    original: 1.0 where the twin keeps all of the original's navigable floor)."""
    free_xy = reference.navmap.cell_to_world(np.argwhere(reference.navmap.free))
    return float(other.navmap.is_free(free_xy).mean())


def comparison_poses(
    bundle: SceneBundle, points: int = 6, yaws: int = 4, seed: int = 0
) -> list[tuple[np.ndarray, float]]:
    """``points`` spread-out free points of ``bundle``, each seen along ``yaws`` headings."""
    xy = bundle.navmap.cell_to_world(spread_free_cells(bundle.navmap, points, seed))
    offset = np.random.default_rng(seed).uniform(0, 2 * np.pi)
    return [(p, float(offset + 2 * np.pi * k / yaws)) for p in xy for k in range(yaws)]


def render_views(
    bundle: SceneBundle, poses: list[tuple[np.ndarray, float]], eye_z: float, size: int
) -> list[np.ndarray]:
    """RGB views of ``bundle`` at ``poses`` with the camera at height ``eye_z``."""
    viewer = BundleViewer(bundle, size, size)
    viewer.eye_z = eye_z
    return [viewer.view(xy, yaw).rgb for xy, yaw in poses]


def compare_views(
    reference: SceneBundle, others: list[SceneBundle], points: int = 6, yaws: int = 4, size: int = 64, seed: int = 0
) -> ViewComparison:
    """Render the reference and the others from the reference's poses, at the reference's camera height."""
    poses = comparison_poses(reference, points, yaws, seed)
    eye_z = reference.navmap.floor_z + CAMERA_HEIGHT
    return ViewComparison(
        poses=poses,
        reference=render_views(reference, poses, eye_z, size),
        others={b.name: render_views(b, poses, eye_z, size) for b in others},
    )


def save_comparison(cmp: ViewComparison, reference_name: str, out: Path, columns: int = 6) -> Path:
    """A PNG with one row per bundle (reference first), the MAE of each in its row's label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from astarnav_core.atomic import atomic_file

    rows = [(reference_name, cmp.reference)] + [
        (f"{name}  (RGB error {cmp.mae(name):.1f})", views) for name, views in cmp.others.items()
    ]
    step = max(1, len(cmp.poses) // columns)
    picks = list(range(0, len(cmp.poses), step))[:columns]
    fig, axes = plt.subplots(len(rows), len(picks), figsize=(1.8 * len(picks), 2.0 * len(rows)), dpi=110, squeeze=False)
    for r, (label, views) in enumerate(rows):
        for c, k in enumerate(picks):
            axes[r, c].imshow(views[k])
            axes[r, c].set_axis_off()
        axes[r, 0].set_title(label, fontsize=8, loc="left")
    fig.tight_layout()
    with atomic_file(Path(out)) as fh:
        fig.savefig(fh, format="png")
    plt.close(fig)
    return Path(out)
