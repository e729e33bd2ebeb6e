"""Level a scan: rotate it so its floor is z = 0, from the dominant horizontal plane, whatever its up axis.

Planes come from open3d's RANSAC ``segment_plane`` on a point sample of the mesh. The floor is, among the large
planes whose normal is "up", the lowest. "Up" is the cameras' mean up direction where the scan's poses are known,
else the normal shared by the most plane points (floor and ceiling), its sign chosen so most points lie low
(a floor is seen more, and holds the furniture).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from astarnav_core.extras import require

from .errors import SceneError

UP_AXES = {"x": [1, 0, 0], "-x": [-1, 0, 0], "y": [0, 1, 0], "-y": [0, -1, 0], "z": [0, 0, 1], "-z": [0, 0, -1]}
SAMPLE_POINTS = 30000
PLANE_DISTANCE = 0.03  # metres: RANSAC inlier band
MAX_PLANES = 6
MIN_PLANE_SHARE = 0.04  # a plane holds at least this share of the sample
HINT_CONE_DEG = 45.0  # a floor normal within this of the cameras' mean up (biased where they look down)
PARALLEL_DEG = 15.0


@dataclass
class Plane:
    normal: np.ndarray  # unit
    centroid: np.ndarray
    inliers: int


@dataclass
class Levelling:
    """The rigid transform that levels a scan, and what it was found from."""

    transform: np.ndarray
    tilt_deg: float  # angle between the scan's floor normal and +z before levelling
    method: str

    def to_dict(self) -> dict:
        return {
            "transform": self.transform.round(6).tolist(),
            "tilt_deg": round(self.tilt_deg, 3),
            "method": self.method,
        }


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` to unit vector ``b``."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(np.dot(a, b))
    if c < -1 + 1e-9:  # opposite: half a turn about any axis normal to a
        axis = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def find_planes(points: np.ndarray, seed: int = 0) -> list[Plane]:
    """Up to MAX_PLANES large planes, largest first, each refit by least squares on its inliers."""
    o3d = require("open3d", "scans", "finding a scan's floor plane")
    o3d.utility.random.seed(seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    planes: list[Plane] = []
    for _ in range(MAX_PLANES):
        if len(cloud.points) < MIN_PLANE_SHARE * len(points):
            break
        _, inliers = cloud.segment_plane(PLANE_DISTANCE, 3, 1000)
        if len(inliers) < MIN_PLANE_SHARE * len(points):
            break
        pts = np.asarray(cloud.points)[inliers]
        centroid = pts.mean(axis=0)
        normal = np.linalg.svd(pts - centroid, full_matrices=False)[2][-1]
        planes.append(Plane(normal, centroid, len(inliers)))
        cloud = cloud.select_by_index(inliers, invert=True)
    return planes


def up_from_planes(planes: list[Plane], points: np.ndarray) -> np.ndarray:
    """The normal shared by the most plane points, signed so that most points lie in the lower half."""
    cos = np.cos(np.radians(PARALLEL_DEG))
    groups = [[p for p in planes if abs(np.dot(p.normal, q.normal)) >= cos] for q in planes]
    best = max(groups, key=lambda g: sum(p.inliers for p in g))
    up = best[0].normal
    h = points @ up
    return up if np.median(h) < (h.min() + h.max()) / 2 else -up


def find_floor(planes: list[Plane], up: np.ndarray, cone_deg: float) -> Plane | None:
    """The lowest of the large planes facing ``up`` (within ``cone_deg``), its normal signed up."""
    facing = [p for p in planes if abs(np.dot(p.normal, up)) >= np.cos(np.radians(cone_deg))]
    if not facing:
        return None
    largest = max(p.inliers for p in facing)
    floor = min((p for p in facing if p.inliers >= 0.5 * largest), key=lambda p: float(np.dot(p.centroid, up)))
    normal = floor.normal if np.dot(floor.normal, up) > 0 else -floor.normal
    return Plane(normal, floor.centroid, floor.inliers)


def level_transform(mesh: trimesh.Trimesh, camera_up: np.ndarray | None = None, seed: int = 0) -> Levelling:
    """The rotation (and shift) that puts ``mesh``'s floor at z = 0 facing +z. ``camera_up``: the scan's mean
    camera up direction, where known."""
    points = np.asarray(trimesh.sample.sample_surface(mesh, SAMPLE_POINTS, seed=seed)[0], dtype=np.float64)
    planes = find_planes(points, seed)
    if not planes:
        raise SceneError("levelling: no large plane in the scan (no floor to level on); pass --up z to skip")
    hint = camera_up is not None and np.linalg.norm(camera_up) > 0.5
    if hint:
        up, method, cone = camera_up / np.linalg.norm(camera_up), "floor plane nearest the cameras' up", HINT_CONE_DEG
    else:
        up, method, cone = up_from_planes(planes, points), "floor plane of the most common plane normal", PARALLEL_DEG
    floor = find_floor(planes, up, cone)
    if floor is None:
        raise SceneError(
            f"levelling: no large plane within {cone:g} deg of the cameras' up: no floor found; pass --up AXIS"
        )
    transform = np.eye(4)
    transform[:3, :3] = rotation_between(floor.normal, np.array([0.0, 0.0, 1.0]))
    transform[2, 3] = -float(transform[:3, :3][2] @ floor.centroid)
    tilt = float(np.degrees(np.arccos(np.clip(floor.normal[2], -1.0, 1.0))))
    return Levelling(transform, tilt, method)


def axis_transform(up: str) -> Levelling:
    """The rotation taking the named axis (``x``, ``-y``, ...) to +z: the scan's up, given."""
    if up not in UP_AXES:
        raise SceneError(f"--up {up!r}: expected auto or one of {', '.join(UP_AXES)}")
    transform = np.eye(4)
    transform[:3, :3] = rotation_between(np.asarray(UP_AXES[up], dtype=np.float64), np.array([0.0, 0.0, 1.0]))
    tilt = float(np.degrees(np.arccos(np.clip(UP_AXES[up][2], -1, 1))))
    return Levelling(transform, tilt, f"--up {up}")


def level_mesh(
    mesh: trimesh.Trimesh, up: str = "auto", camera_up: np.ndarray | None = None
) -> tuple[trimesh.Trimesh, Levelling]:
    """``mesh`` levelled (a copy): from its floor plane for ``up`` auto, else by turning the named axis to +z."""
    levelling = level_transform(mesh, camera_up) if up == "auto" else axis_transform(up)
    levelled = mesh.copy()
    levelled.apply_transform(levelling.transform)
    return levelled, levelling


def cameras_up(poses: list[np.ndarray]) -> np.ndarray | None:
    """Mean up direction (-y of OpenCV cameras) of camera-to-world poses; None where there are none."""
    if not poses:
        return None
    return -np.mean([p[:3, 1] for p in poses], axis=0)


def level_scene(scene: trimesh.Scene) -> tuple[trimesh.Scene, Levelling]:
    """A copy of an imported scene levelled on its floor plane (no cameras: the most common plane normal)."""
    from .bundle import as_mesh

    levelling = level_transform(as_mesh(scene))
    levelled = scene.copy()
    levelled.apply_transform(levelling.transform)
    return levelled, levelling
