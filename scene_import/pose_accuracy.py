"""How good estimated camera poses are: ATE RMSE after a rigid (Umeyama) alignment, and how well the twin
fused with them agrees with the original home's navigable map."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bundle import SceneBundle
from .navmap import NavMap, compute_navmap
from .sequences.frame import Frame


def camera_centres(extrinsics: list[np.ndarray]) -> np.ndarray:
    """World positions (N, 3) of cameras given their world->camera 4x4 extrinsics."""
    return np.array([-e[:3, :3].T @ e[:3, 3] for e in extrinsics])


def axis_points(extrinsics: list[np.ndarray]) -> np.ndarray:
    """Each camera's centre and the points 1 m along its optical and image-down axes (3N, 3): aligning these
    fixes the rotation about a straight walk, which the centres alone leave free."""
    centres = camera_centres(extrinsics)
    axes = [centres + np.array([e[k, :3] for e in extrinsics]) for k in (2, 1)]
    return np.concatenate([centres, *axes])


def rigid_alignment(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The 4x4 rotation + translation (no scale) taking points ``source`` (N, 3) closest to ``target``
    in least squares (Umeyama 1991 with the scale fixed to 1)."""
    mu_s, mu_t = source.mean(0), target.mean(0)
    cov = (target - mu_t).T @ (source - mu_s) / len(source)
    u, _, vt = np.linalg.svd(cov)
    d = np.eye(3)
    d[2, 2] = np.sign(np.linalg.det(u @ vt))
    rot = u @ d @ vt
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = mu_t - rot @ mu_s
    return out


def ate_rmse(estimated: list[np.ndarray], truth: list[np.ndarray]) -> tuple[float, np.ndarray]:
    """(ATE RMSE in meters, the 4x4 alignment taking the estimated world into the true one)."""
    est, gt = camera_centres(estimated), camera_centres(truth)
    align = rigid_alignment(est, gt)
    moved = est @ align[:3, :3].T + align[:3, 3]
    return float(np.sqrt(np.mean(np.sum((moved - gt) ** 2, axis=1)))), align


def moved_extrinsics(extrinsics: list[np.ndarray], world_from_old: np.ndarray) -> list[np.ndarray]:
    """Extrinsics re-expressed after moving the world by ``world_from_old`` (new world <- old world)."""
    old_from_world = np.linalg.inv(world_from_old)
    return [e @ old_from_world for e in extrinsics]


def observed_cells(nav: NavMap, frames: list[dict], extrinsics: list[np.ndarray], reach: float = 4.0) -> np.ndarray:
    """Bool grid of ``nav``'s cells that the frames' depth readings (within ``reach`` m) land in, under the agent's
    height: the part of the home a walk-through can tell anything about."""
    from .pose_estimation import backprojected_points

    points = backprojected_points(frames, extrinsics, stride=2, max_depth=reach)
    points = points[points[:, 2] < nav.floor_z + nav.config.agent_height]
    ij = nav.world_to_cell(points)
    ij = ij[nav.in_grid(ij)]
    seen = np.zeros(nav.shape, dtype=bool)
    seen[ij[:, 0], ij[:, 1]] = True
    return seen


def free_cell_agreement(original: NavMap, twin: NavMap, observed: np.ndarray) -> float:
    """Fraction of the ``observed`` cells of ``original`` on which ``twin`` agrees whether the cell is free."""
    xy = original.cell_to_world(np.argwhere(observed))
    return float(np.mean(twin.is_free(xy) == original.free[observed]))


@dataclass
class PoseScore:
    """One method's poses on a walk-through with known truth."""

    method: str
    frames: int
    registered: int
    ate_rmse: float  # meters
    agreement: float  # fraction of observed cells
    seconds: float


def as_frame(frame: dict, extrinsic: np.ndarray) -> Frame:
    """An unposed frame dict (``pose_estimation.read_unposed_frames``) as the sequence readers' ``Frame``, posed."""
    fields = ("width", "height", "color", "depth", "depth_scale")
    return Frame(
        Path(frame["color"]).stem, **{k: frame[k] for k in fields}, K=frame["K"], pose=np.linalg.inv(extrinsic)
    )


def score_method(original: SceneBundle, frames: list[dict], truth: list[np.ndarray], method: str) -> PoseScore:
    """Estimate ``frames``' poses by ``method`` (``truth`` to score the true poses themselves), then measure
    the ATE and fuse a twin (TSDF, as ``scenes fuse`` does) in the true world (the ATE's rigid alignment) to
    measure its free-cell agreement with ``original``."""
    from .pose_estimation import estimate_poses
    from .scan import fuse_tsdf

    start = time.perf_counter()
    if method == "truth":
        posed, extrinsics, seconds = frames, truth, 0.0
    else:
        result = estimate_poses(frames, method)
        seconds = time.perf_counter() - start
        posed, extrinsics = result.frames, [f["extrinsic"] for f in result.frames]
    index = {str(f["color"]): i for i, f in enumerate(frames)}
    matched = [truth[index[str(f["color"])]] for f in posed]
    ate, _ = ate_rmse(extrinsics, matched)
    align = rigid_alignment(axis_points(extrinsics), axis_points(matched))  # a straight walk leaves roll free
    aligned = moved_extrinsics(extrinsics, align)
    twin = compute_navmap(fuse_tsdf([as_frame(f, e) for f, e in zip(posed, aligned, strict=True)]))
    seen = observed_cells(original.navmap, frames, truth)
    agreement = free_cell_agreement(original.navmap, twin, seen)
    return PoseScore(method, len(frames), len(posed), ate, agreement, seconds)
