"""Redwood / open3d: ``trajectory.log`` (per frame ``i j n`` then a 4x4 camera-to-world), an intrinsic JSON as
open3d writes ``PinholeCameraIntrinsic`` (``camera_intrinsic.json`` or ``intrinsic.json``), colour in ``color/``
or ``image/``, depth in ``depth/`` (millimetres), frames in name order."""

from __future__ import annotations

from pathlib import Path

from ..errors import SceneError
from .checks import FrameFiles, build_frames
from .folders import paired_images
from .frame import Frame, ReadOptions
from .intrinsics import find_intrinsics
from .poses import read_trajectory_log
from .registry import SequenceFormat, format_depth_scale, register_format

DEPTH_SCALE = 1000.0
INTRINSIC_NAMES = ("camera_intrinsic.json", "intrinsic.json")


def read_redwood(folder: Path, options: ReadOptions) -> list[Frame]:
    images = paired_images(folder)
    log = folder / "trajectory.log"
    poses: dict[int, object] = {}
    for i, pose in read_trajectory_log(log):
        if not 0 <= i < len(images):
            raise SceneError(f"{log}: pose for frame {i}, but there are {len(images)} frames (0-{len(images) - 1})")
        poses[i] = pose
    files = [FrameFiles(name, c, d, poses.get(k)) for k, (name, c, d) in enumerate(images)]
    intrinsics = find_intrinsics(folder, options, INTRINSIC_NAMES)
    what = f"Redwood frames in {folder}"
    return build_frames(files, intrinsics, format_depth_scale(options, DEPTH_SCALE), options, what)


def is_redwood(folder: Path) -> bool:
    return (folder / "trajectory.log").is_file()


register_format(
    SequenceFormat(
        "redwood",
        "trajectory.log, camera_intrinsic.json (open3d), color/|image/, depth/ (mm)",
        DEPTH_SCALE,
        is_redwood,
        read_redwood,
    )
)
