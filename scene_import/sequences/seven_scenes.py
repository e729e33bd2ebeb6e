"""7-Scenes / 3DMatch: ``frame-XXXXXX.color.png`` (or ``.jpg``), ``frame-XXXXXX.depth.png`` (millimetres, 65535 =
no reading), ``frame-XXXXXX.pose.txt`` (4x4 camera-to-world), ``camera-intrinsics.txt`` (3x3). A folder of
``seq-XX/`` sequences (7-Scenes) reads as one sequence in the scene's shared frame."""

from __future__ import annotations

from pathlib import Path

from ..errors import SceneError
from .checks import FrameFiles, build_frames
from .frame import Frame, ReadOptions
from .intrinsics import find_intrinsics
from .poses import read_matrix_file
from .registry import SequenceFormat, format_depth_scale, register_format

DEPTH_SCALE = 1000.0
DEPTH_SUFFIX = ".depth.png"
SEVEN_SCENES_HINT = "Microsoft's 7-Scenes Kinect: --fx 585 --fy 585 --cx 320 --cy 240"


def sequence_dirs(folder: Path) -> list[Path]:
    """``folder`` itself where it holds frames, else its ``seq-*`` subfolders that do."""
    if any(folder.glob(f"frame-*{DEPTH_SUFFIX}")):
        return [folder]
    return sorted(d for d in folder.glob("seq-*") if d.is_dir() and any(d.glob(f"frame-*{DEPTH_SUFFIX}")))


def color_file(seq: Path, stem: str) -> Path:
    """The frame's colour image (png, else jpg); the png path where neither is there (named as missing)."""
    for ext in (".png", ".jpg"):
        if (seq / f"{stem}.color{ext}").is_file():
            return seq / f"{stem}.color{ext}"
    return seq / f"{stem}.color.png"


def frame_files(seq: Path, prefix: str, require_poses: bool) -> list[FrameFiles]:
    files = []
    for depth in sorted(seq.glob(f"frame-*{DEPTH_SUFFIX}")):
        stem = depth.name.removesuffix(DEPTH_SUFFIX)
        pose_txt = seq / f"{stem}.pose.txt"
        if not pose_txt.is_file() and require_poses:
            raise SceneError(f"{pose_txt}: missing (frame {prefix}{stem} has a depth image but no pose)")
        pose = read_matrix_file(pose_txt) if pose_txt.is_file() else None
        files.append(FrameFiles(f"{prefix}{stem}", color_file(seq, stem), depth, pose))
    return files


def read_seven_scenes(folder: Path, options: ReadOptions) -> list[Frame]:
    seqs = sequence_dirs(folder)
    if not seqs:
        raise SceneError(f"{folder}: no frame-XXXXXX{DEPTH_SUFFIX} files here or in seq-XX/ folders")
    files = [
        f for seq in seqs for f in frame_files(seq, "" if seq == folder else f"{seq.name}/", options.require_poses)
    ]
    try:
        intrinsics = find_intrinsics(folder if (folder / "camera-intrinsics.txt").is_file() else seqs[0], options)
    except SceneError as exc:
        raise SceneError(f"{exc} ({SEVEN_SCENES_HINT})") from None
    what = f"7-Scenes frames in {folder}"
    return build_frames(files, intrinsics, format_depth_scale(options, DEPTH_SCALE), options, what)


def is_seven_scenes(folder: Path) -> bool:
    return bool(sequence_dirs(folder))


register_format(
    SequenceFormat(
        "7scenes",
        "frame-XXXXXX.color.png|jpg, .depth.png (mm), .pose.txt, camera-intrinsics.txt (or seq-XX/ of those)",
        DEPTH_SCALE,
        is_seven_scenes,
        read_seven_scenes,
    )
)
