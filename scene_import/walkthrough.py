"""A walk-through RGB-D sequence of a bundle: a person carrying a camera along A* paths between far points.

The frames go into a folder without poses (``rgb/``, ``depth/`` in millimetres, ``intrinsics.json`` in open3d's
pinhole format); the true world->camera extrinsics come back to the caller, who decides whether to withhold them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d
from tqdm import tqdm

from astarnav_core.atomic import atomic_dir

from .bundle import SceneBundle
from .navmap import spread_free_cells

DEPTH_SCALE = 1000.0  # depth PNG units per meter (as scan.py writes them)


@dataclass(frozen=True)
class WalkPose:
    """One camera pose of a walk: world xy, heading and downward tilt (radians)."""

    xy: np.ndarray
    yaw: float
    pitch: float


def walk_path(bundle: SceneBundle, stops: int = 3, margin: float = 0.3, seed: int = 0) -> np.ndarray:
    """World xy polyline (M, 2) along A* paths through ``stops`` far-apart free points of the largest island."""
    from curricula.planner import AStarPlanner

    nav = bundle.navmap
    points = nav.cell_to_world(spread_free_cells(nav, stops, seed))
    planner = AStarPlanner(nav, margin=margin)
    legs = [planner.plan(a, b).points for a, b in zip(points[:-1], points[1:], strict=True)]
    return np.concatenate([legs[0]] + [leg[1:] for leg in legs[1:]])


def walk_poses(
    path: np.ndarray, frames: int, step: float = 0.1, pitch_deg: float = 15.0, turn_smoothing: float = 0.6
) -> list[WalkPose]:
    """``frames`` poses ``step`` meters apart from the start of ``path`` (closer where the path is shorter),
    heading along it, turns smoothed over ``turn_smoothing`` meters (a person turns gradually, not on the spot)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    fine = np.linspace(0.0, min(cum[-1], step * (frames - 1)), max(frames * 10, 200))
    xy = np.stack([np.interp(fine, cum, path[:, k]) for k in (0, 1)], axis=-1)
    fine_step = fine[1] - fine[0]
    xy = np.stack([gaussian_filter1d(xy[:, k], turn_smoothing / fine_step, mode="nearest") for k in (0, 1)], axis=-1)
    d = np.gradient(xy, axis=0)
    yaw = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    yaw = gaussian_filter1d(yaw, turn_smoothing / fine_step, mode="nearest")
    picks = np.linspace(0, len(fine) - 1, frames).round().astype(int)
    return [WalkPose(xy[i], float(yaw[i]), float(np.deg2rad(pitch_deg))) for i in picks]


def write_walkthrough(
    bundle: SceneBundle,
    out_dir: Path,
    frames: int = 40,
    width: int = 128,
    height: int = 128,
    step: float = 0.1,
    stops: int = 3,
    overwrite: bool = False,
) -> list[np.ndarray]:
    """Render a walk through ``bundle`` into ``out_dir`` (atomically); return the true extrinsics per frame."""
    import open3d as o3d

    from .scan import render_viewpoints
    from .sequences.writers import save_depth, save_rgb

    extrinsics = []
    with atomic_dir(Path(out_dir), "scan", overwrite=overwrite) as tmp:
        (tmp / "rgb").mkdir()
        (tmp / "depth").mkdir()
        poses = walk_poses(walk_path(bundle, stops), frames, step)
        views = render_viewpoints(bundle, ((p.xy, p.yaw, p.pitch) for p in poses), width, height)
        for i, frame in enumerate(tqdm(views, total=len(poses), desc="walk-through: rendering", unit="frame")):
            save_rgb(tmp / "rgb" / f"{i:05d}.png", frame.rgb)
            save_depth(tmp / "depth" / f"{i:05d}.png", frame.depth, DEPTH_SCALE)
            extrinsics.append(np.linalg.inv(frame.pose))
            K = frame.K
        intr = o3d.camera.PinholeCameraIntrinsic(width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        o3d.io.write_pinhole_camera_intrinsic(str(tmp / "intrinsics.json"), intr)
    return extrinsics
