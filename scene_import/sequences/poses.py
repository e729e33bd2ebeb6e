"""Pose and list files of RGB-D sequences: 4x4 matrices, TUM trajectory lines, timestamped file lists.

Every parser names the file and line of what it cannot read. Poses are camera-to-world, 4x4.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import SceneError


def content_lines(path: Path) -> Iterator[tuple[int, list[str]]]:
    """(line number, fields) of every line that is not blank or a ``#`` comment."""
    if not Path(path).is_file():
        raise SceneError(f"{path}: missing")
    with open(path, errors="replace") as fh:
        for number, line in enumerate(fh, start=1):
            fields = line.split("#", 1)[0].replace(",", " ").split()
            if fields:
                yield number, fields


def numbers(fields: list[str], path: Path, line: int, count: int | None = None) -> np.ndarray:
    """``fields`` as finite floats (``count`` of them where given); SceneError at ``path:line`` otherwise."""
    try:
        values = np.array([float(v) for v in fields], dtype=np.float64)
    except ValueError:
        raise SceneError(f"{path}:{line}: unreadable pose line {' '.join(fields)!r} (expected numbers)") from None
    if count is not None and len(values) != count:
        raise SceneError(f"{path}:{line}: {len(values)} numbers, expected {count}")
    if not np.all(np.isfinite(values)):
        raise SceneError(f"{path}:{line}: pose line holds a NaN or infinite number")
    return values


def rigid(matrix: np.ndarray, path: Path, line: int) -> np.ndarray:
    """A 4x4 pose, checked to be a rotation plus a translation (bottom row 0 0 0 1)."""
    ok = np.allclose(matrix[3], [0, 0, 0, 1], atol=1e-6) and np.allclose(
        matrix[:3, :3] @ matrix[:3, :3].T, np.eye(3), atol=1e-3
    )
    if not ok or np.linalg.det(matrix[:3, :3]) < 0:
        raise SceneError(f"{path}:{line}: not a rigid camera pose (rotation + translation, last row 0 0 0 1)")
    return matrix


def tum_pose(values: np.ndarray, path: Path, line: int) -> np.ndarray:
    """``tx ty tz qx qy qz qw`` (TUM, camera-to-world) as a 4x4."""
    q = values[3:7]
    if abs(np.linalg.norm(q) - 1.0) > 0.01:
        raise SceneError(f"{path}:{line}: quaternion qx qy qz qw has norm {np.linalg.norm(q):.3f}, not 1")
    from scipy.spatial.transform import Rotation

    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat(q).as_matrix()  # scipy's order is x y z w, TUM's too
    pose[:3, 3] = values[:3]
    return pose


def pose_to_tum(pose: np.ndarray) -> list[float]:
    """A 4x4 camera-to-world as ``tx ty tz qx qy qz qw``."""
    from scipy.spatial.transform import Rotation

    return [*pose[:3, 3].tolist(), *Rotation.from_matrix(pose[:3, :3]).as_quat().tolist()]


def read_matrix_file(path: Path) -> np.ndarray:
    """A file holding one 4x4 matrix (4 rows of 4, or 16 numbers on one line)."""
    rows = list(content_lines(path))
    values = np.concatenate([numbers(f, path, n) for n, f in rows]) if rows else np.empty(0)
    if len(values) != 16:
        raise SceneError(f"{path}:1: {len(values)} numbers, expected a 4x4 matrix (16)")
    return rigid(values.reshape(4, 4), path, rows[0][0])


def read_pose_lines(path: Path) -> list[tuple[float | None, np.ndarray]]:
    """One pose a line: 16 numbers (a flattened 4x4), or a TUM line ``[timestamp] tx ty tz qx qy qz qw``.

    Returns (timestamp or None, camera-to-world) per line."""
    poses = []
    for n, fields in content_lines(path):
        values = numbers(fields, path, n)
        if len(values) == 16:
            poses.append((None, rigid(values.reshape(4, 4), path, n)))
        elif len(values) in (7, 8):
            stamp = float(values[0]) if len(values) == 8 else None
            poses.append((stamp, tum_pose(values[-7:], path, n)))
        else:
            raise SceneError(
                f"{path}:{n}: {len(values)} numbers, expected 16 (a 4x4) or 8 (timestamp tx ty tz qx qy qz qw)"
            )
    return poses


def read_stamped_files(path: Path) -> list[tuple[float, str]]:
    """TUM's ``rgb.txt`` / ``depth.txt``: ``timestamp filename`` per line."""
    entries = []
    for n, fields in content_lines(path):
        if len(fields) != 2:
            raise SceneError(f"{path}:{n}: expected 'timestamp filename', found {len(fields)} fields")
        entries.append((float(numbers(fields[:1], path, n)[0]), fields[1]))
    if not entries:
        raise SceneError(f"{path}: lists no frames")
    return entries


def associate(first: list[float], second: list[float], max_diff: float) -> dict[int, int]:
    """TUM's associate.py: pair stamps closest first, each used once, ``|a - b| < max_diff``; index -> index."""
    a, b = np.asarray(first), np.asarray(second)
    if len(a) == 0 or len(b) == 0:
        return {}
    diff = np.abs(a[:, None] - b[None, :])
    i, j = np.nonzero(diff < max_diff)
    order = np.argsort(diff[i, j], kind="stable")
    pairs: dict[int, int] = {}
    used: set[int] = set()
    for k in order:
        if i[k] not in pairs and j[k] not in used:
            pairs[int(i[k])] = int(j[k])
            used.add(int(j[k]))
    return dict(sorted(pairs.items()))


def read_trajectory_log(path: Path) -> list[tuple[int, np.ndarray]]:
    """open3d / Redwood ``trajectory.log``: per frame a line ``i j n`` (``i``: the frame's
    index in the sorted images) then 4 rows of a camera-to-world 4x4; returns (i, pose) per block."""
    lines = list(content_lines(path))
    if len(lines) % 5:
        n = lines[-1][0] if lines else 1
        raise SceneError(f"{path}:{n}: {len(lines)} lines, expected blocks of 5 ('i j n' then a 4x4)")
    poses = []
    for k in range(0, len(lines), 5):
        n, head = lines[k]
        frame = numbers(head, path, n, 3)
        rows = [numbers(f, path, m, 4) for m, f in lines[k + 1 : k + 5]]
        poses.append((int(frame[0]), rigid(np.stack(rows), path, lines[k + 1][0])))
    return poses
