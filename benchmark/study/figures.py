"""A study's figures: training curves (mean and band across seeds) and the paper's test-paths figure."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.policy.plots import draw_navmap, plt, save_figure, smooth

from .report import RunResult, by_row

CURVE_POINTS = 200
PATH_AGENTS = ("pointnav", "swp10", "fwp")  # the paper's trajectory figure
PATH_EPISODES = 8
COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _curve(run: RunResult, metric: str, grid: np.ndarray) -> np.ndarray | None:
    h = run.history
    if not h or len(h.get("episode", [])) < 2:
        return None
    values = smooth(np.asarray(h[metric]), max(10, len(h[metric]) // 50))
    return np.interp(grid, np.asarray(h["episode"]), values, right=np.nan)


def plot_curves(results: Sequence[RunResult], path: Path, title: str = "") -> Path:
    """Success and SPL against training episodes: mean across seeds, band = min..max; dotted: stage changes."""
    by = by_row(results)
    last = max((r.history["episode"][-1] for r in results if r.history.get("episode")), default=1.0)
    grid = np.linspace(1, last, CURVE_POINTS)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharex=True)
    for k, (cur, runs) in enumerate(by.items()):
        color = COLORS[k % len(COLORS)]
        for ax, metric in zip(axes, ("success", "spl"), strict=True):
            curves = [c for c in (_curve(r, metric, grid) for r in runs) if c is not None]
            if not curves:
                continue
            stack = np.vstack(curves)
            with warnings.catch_warnings():  # past the shortest run a column may be all NaN: drawn as a gap
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, low, high = (f(stack, axis=0) for f in (np.nanmean, np.nanmin, np.nanmax))
            ax.plot(grid, mean, color=color, label=f"{cur} ({len(curves)} seed{'s' if len(curves) > 1 else ''})")
            ax.fill_between(grid, low, high, color=color, alpha=0.18, lw=0)
            h = runs[0].history
            stage = np.asarray(h["stage"])
            for i in np.nonzero(np.diff(stage))[0]:
                ax.axvline(h["episode"][i + 1], color=color, lw=0.7, ls=":")
    for ax, label in zip(axes, ("training success (running mean)", "training SPL (running mean)"), strict=True):
        ax.set_xlabel("training episodes")
        ax.set_ylabel(label)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(loc="lower right", fontsize=8)
    else:
        axes[0].text(
            0.5,
            0.5,
            "no finished run with a training history yet",
            ha="center",
            va="center",
            transform=axes[0].transAxes,
        )
    fig.suptitle(title + "  (band: min-max over seeds; dotted: curriculum stage changes of the first seed)")
    save_figure(fig, path)
    return Path(path)


def plot_paths(navmap: Any, agents: dict[str, dict[str, Any]], path: Path, episodes: int = PATH_EPISODES) -> Path:
    """The same test episodes driven by each agent on the top-down map, each agent's SPL in the legend.

    ``agents``: name -> {"trajectories": [{"xy": [[x, y], ...], "goal": [x, y]}, ...], "spl": [per episode]}.
    """
    n = min([episodes, *(len(a["trajectories"]) for a in agents.values())]) if agents else 0
    cols = 4
    rows = max(1, -(-n // cols))
    nx, ny = navmap.free.shape
    aspect = min(2.0, max(0.5, ny / nx))  # each panel as tall as the map, so the rows stand without gaps
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, (4 * aspect + 0.4) * rows), squeeze=False)
    for i, ax in enumerate(axes.flat):
        if i >= n:
            ax.axis("off")
            continue
        draw_navmap(ax, navmap)
        for k, (name, a) in enumerate(agents.items()):
            t = a["trajectories"][i]
            xy = np.asarray(t["xy"])[:, :2]
            ax.plot(xy[:, 0], xy[:, 1], color=COLORS[k % len(COLORS)], lw=1.4, label=f"{name} SPL {a['spl'][i]:.2f}")
            ax.plot(xy[0, 0], xy[0, 1], "o", color="k", ms=4)
            if t.get("goal") is not None:
                ax.plot(t["goal"][0], t["goal"][1], "*", color="gold", mec="k", ms=11)
        ax.set_title(f"test episode {i}", fontsize=9)
        ax.legend(fontsize=7, loc="best")
        ax.set_xticks([])
        ax.set_yticks([])
    if n == 0:
        axes.flat[0].text(0.5, 0.5, "no agent with test paths yet", ha="center", va="center")
    save_figure(fig, path)
    return Path(path)
