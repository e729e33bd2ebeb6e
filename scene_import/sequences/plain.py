"""A plain folder: ``rgb/``|``color/``|``images/`` and ``depth/`` (millimetres), frames in name order, an
intrinsics file, and ``poses.txt`` with one camera-to-world pose a line per frame (16 numbers of a flattened 4x4,
or a TUM line ``[timestamp] tx ty tz qx qy qz qw``). Without ``poses.txt`` the frames have no pose."""

from __future__ import annotations

from pathlib import Path

from ..errors import SceneError
from .checks import FrameFiles, build_frames
from .folders import has_image_folders, paired_images
from .frame import Frame, ReadOptions
from .intrinsics import find_intrinsics
from .poses import read_pose_lines
from .registry import SequenceFormat, format_depth_scale, register_format

DEPTH_SCALE = 1000.0


def read_plain(folder: Path, options: ReadOptions) -> list[Frame]:
    images = paired_images(folder)
    poses_txt = folder / "poses.txt"
    poses: list = [None] * len(images)
    if poses_txt.is_file():
        poses = [pose for _, pose in read_pose_lines(poses_txt)]
        if len(poses) != len(images):
            raise SceneError(
                f"{poses_txt}: {len(poses)} poses for {len(images)} frames: one pose a line, per frame in name order"
            )
    elif options.require_poses:
        raise SceneError(f"{poses_txt}: missing (one pose a line per frame), or pass --estimate-poses")
    files = [FrameFiles(name, c, d, pose) for (name, c, d), pose in zip(images, poses, strict=True)]
    intrinsics = find_intrinsics(folder, options)
    what = f"frames in {folder}"
    return build_frames(files, intrinsics, format_depth_scale(options, DEPTH_SCALE), options, what)


def is_plain(folder: Path) -> bool:
    return has_image_folders(folder)


register_format(
    SequenceFormat(
        "plain",
        "rgb/|color/|images/, depth/ (mm), poses.txt (4x4 or TUM lines), intrinsics.json|camera.yaml",
        DEPTH_SCALE,
        is_plain,
        read_plain,
        priority=90,  # TUM, Redwood and COLMAP folders have colour and depth folders too
    )
)
