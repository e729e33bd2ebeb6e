"""Poses when there are none: estimate the camera poses of an RGB-D sequence, then level its world.

``estimate_poses(frames, method)`` takes frame dicts (``K``, ``width``, ``height``, ``color`` and ``depth``
paths, optional ``depth_scale``; any ``extrinsic`` is ignored) and returns them with a world->camera
``extrinsic`` (OpenCV, meters) in a world whose floor is z = 0 and whose up is +z. Methods: ``odometry``
(open3d RGB-D odometry + pose graph, ``pose_odometry``) and ``sfm`` (pycolmap, ``pose_sfm``).
``read_unposed_frames`` reads a folder of ``rgb/`` and ``depth/`` images with ``intrinsics.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from astarnav_core.extras import require

from .errors import SceneError

METHODS = ("odometry", "sfm")
DEFAULT_METHOD = "odometry"  # measured with bench/pose_estimation.py (docs/scans.md)
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


@dataclass
class EstimatedPoses:
    """Frames that got a pose (with ``extrinsic``) and how many of how many registered."""

    frames: list[dict]
    method: str
    total: int

    @property
    def registered(self) -> int:
        return len(self.frames)


def image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)


def read_unposed_frames(folder: Path, depth_scale: float = 1000.0) -> list[dict]:
    """Frames of ``folder/rgb/*``, ``folder/depth/*`` (paired in name order) and ``folder/intrinsics.json``
    (open3d's PinholeCameraIntrinsic JSON); depth in ``depth_scale`` units per meter (default millimetres)."""
    o3d = require("open3d", "scans", "reading RGB-D frames")

    folder = Path(folder)
    for part in ("rgb", "depth", "intrinsics.json"):
        if not (folder / part).exists():
            raise SceneError(f"{folder}: no {part} (an unposed sequence has rgb/, depth/ and intrinsics.json)")
    intr = o3d.io.read_pinhole_camera_intrinsic(str(folder / "intrinsics.json"))
    if intr.width <= 0 or intr.height <= 0:
        raise SceneError(f"{folder / 'intrinsics.json'}: not an open3d pinhole intrinsic (width, height, matrix)")
    colors, depths = image_files(folder / "rgb"), image_files(folder / "depth")
    if len(colors) != len(depths) or not colors:
        raise SceneError(f"{folder}: {len(colors)} colour images but {len(depths)} depth images")
    frames = []
    for color, depth in zip(colors, depths, strict=True):
        for path in (color, depth):
            with Image.open(path) as im:
                if im.size != (intr.width, intr.height):
                    raise SceneError(f"{path}: {im.size[0]}x{im.size[1]} px, intrinsics.json says "
                                     f"{intr.width}x{intr.height}")  # fmt: skip
        frames.append({"K": np.asarray(intr.intrinsic_matrix), "width": intr.width, "height": intr.height,
                       "color": color, "depth": depth, "depth_scale": depth_scale})  # fmt: skip
    return frames


def backprojected_points(
    frames: list[dict], extrinsics: list[np.ndarray], stride: int = 4, max_depth: float = np.inf
) -> np.ndarray:
    """World points (N, 3) of every ``stride``-th pixel with a depth reading (up to ``max_depth``), all frames."""
    out = []
    for f, ext in zip(frames, extrinsics, strict=True):
        depth = np.asarray(Image.open(f["depth"]), dtype=np.float64)[::stride, ::stride] / f.get("depth_scale", 1000.0)
        v, u = np.nonzero((depth > 0) & (depth <= max_depth))
        z = depth[v, u]
        K = f["K"]
        cam = np.stack([(u * stride - K[0, 2]) * z / K[0, 0], (v * stride - K[1, 2]) * z / K[1, 1], z], axis=1)
        world_from_cam = np.linalg.inv(ext)
        out.append(cam @ world_from_cam[:3, :3].T + world_from_cam[:3, 3])
    return np.concatenate(out)


def up_guess(extrinsics: list[np.ndarray]) -> np.ndarray:
    """Up from a carried camera: its right axis stays level, so up is normal to every right axis (sign: opposite
    the image's down); the mean image up where the heading never changes."""
    rights = np.array([e[0, :3] for e in extrinsics])
    down = np.mean([e[1, :3] for e in extrinsics], axis=0)
    _, s, vt = np.linalg.svd(rights)
    up = vt[2] if s[1] > 0.1 * s[0] else -down
    return up if up @ down < 0 else -up


def level_world(frames: list[dict], extrinsics: list[np.ndarray]) -> np.ndarray:
    """The 4x4 transform (levelled world <- estimated world) putting the floor at z = 0 with +z up: the
    dominant plane (open3d ``segment_plane``) of the points well below the cameras."""
    o3d = require("open3d", "scans", "levelling a scan")

    up = up_guess(extrinsics)
    points = backprojected_points(frames, extrinsics)
    heights = points @ up
    eye = np.median([-(e[:3, :3].T @ e[:3, 3]) @ up for e in extrinsics])
    low = points[heights < eye - 0.6]
    if len(low) < 100:
        raise SceneError("levelling: the depth frames see almost no floor below the camera")
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(low)).voxel_down_sample(0.05)
    o3d.utility.random.seed(0)
    plane, _ = cloud.segment_plane(distance_threshold=0.03, ransac_n=3, num_iterations=500)
    normal, offset = np.asarray(plane[:3]) / np.linalg.norm(plane[:3]), plane[3] / np.linalg.norm(plane[:3])
    if normal @ up < 0:
        normal, offset = -normal, -offset
    out = np.eye(4)  # the floor normal . x + offset = 0 becomes z = 0
    out[:3, :3] = rotation_between(normal, np.array([0.0, 0.0, 1.0]))
    out[2, 3] = offset
    return out


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` onto unit vector ``b`` (Rodrigues)."""
    v, c = np.cross(a, b), float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def estimate_poses(frames: list[dict], method: str = DEFAULT_METHOD, level: bool = True) -> EstimatedPoses:
    """Poses for ``frames`` by ``method`` (``odometry`` or ``sfm``), levelled unless ``level`` is False."""
    from .pose_accuracy import moved_extrinsics

    if method not in METHODS:
        raise SceneError(f"pose estimation method {method!r}: choose one of {', '.join(METHODS)}")
    if len(frames) < 3:
        raise SceneError(f"{len(frames)} frame(s): estimating poses needs at least 3")
    if method == "sfm":
        from .pose_sfm import sfm_extrinsics

        found = sfm_extrinsics(frames)
    else:
        from .pose_odometry import odometry_extrinsics

        found = odometry_extrinsics(frames)
    kept = [(f, e) for f, e in zip(frames, found, strict=True) if e is not None]
    posed, extrinsics = [f for f, _ in kept], [e for _, e in kept]
    if level:
        extrinsics = moved_extrinsics(extrinsics, level_world(posed, extrinsics))
    return EstimatedPoses([dict(f, extrinsic=e) for f, e in zip(posed, extrinsics, strict=True)], method, len(frames))


def estimated_frames(folder: Path, method: str = DEFAULT_METHOD) -> list[dict]:
    """The frames of an unposed ``folder`` with estimated, levelled poses (what ``scenes fuse --estimate-poses``
    fuses); prints how many registered."""
    result = estimate_poses(read_unposed_frames(folder), method)
    print(f"poses ({method}): {result.registered} of {result.total} frames registered")
    return result.frames


def pose_estimator(method: str = DEFAULT_METHOD, level: bool = False):
    """A ``Callable[[list[Frame]], list[Frame]]`` for the sequence readers' ``fuse_scan(estimate_poses=...)`` hook:
    it sets each ``Frame.pose`` (camera-to-world) that ``method`` registers and leaves the others None
    (the fuse levels the scan itself, hence ``level`` False)."""

    def estimate(frames: list) -> list:
        fields = ("width", "height", "color", "depth", "depth_scale")
        as_dicts = [dict({k: getattr(f, k) for k in fields}, K=np.asarray(f.K), index=i) for i, f in enumerate(frames)]
        result = estimate_poses(as_dicts, method, level)
        for f in frames:
            f.pose = None
        for d in result.frames:
            frames[d["index"]].pose = np.linalg.inv(d["extrinsic"])
        print(f"poses ({method}): {result.registered} of {result.total} frames registered")
        return frames

    return estimate
