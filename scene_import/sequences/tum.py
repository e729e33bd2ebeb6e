"""TUM RGB-D: ``rgb.txt`` and ``depth.txt`` (``timestamp filename``), ``groundtruth.txt`` (``timestamp tx ty tz qx
qy qz qw``, camera-to-world), depth PNGs at 5000 units per metre. Stamps are associated as TUM's associate.py does
(closest pairs first, each used once, within ``max_time_diff`` seconds). TUM's fr1/fr2/fr3 intrinsics are not in
the folder: they come from --intrinsics, --fx --fy --cx --cy, or a camera.yaml / intrinsics.json beside rgb.txt."""

from __future__ import annotations

from pathlib import Path

from ..errors import SceneError
from .checks import MIN_FRAMES, FrameFiles, build_frames
from .frame import Frame, ReadOptions
from .intrinsics import find_intrinsics
from .poses import associate, read_pose_lines, read_stamped_files
from .registry import SequenceFormat, format_depth_scale, register_format

DEPTH_SCALE = 5000.0


def paired(first: list[float], second: list[float], names: tuple[Path, Path], max_diff: float) -> dict[int, int]:
    """Associated stamps; SceneError where fewer than MIN_FRAMES pair up, naming both files."""
    pairs = associate(first, second, max_diff)
    if len(pairs) < MIN_FRAMES:
        raise SceneError(
            f"{names[0]} and {names[1]}: only {len(pairs)} of {len(first)} stamps have a partner within "
            f"{max_diff:g} s (mismatched frames?); check the files, or raise the time tolerance"
        )
    return pairs


def read_tum(folder: Path, options: ReadOptions) -> list[Frame]:
    rgb_txt, depth_txt, gt_txt = folder / "rgb.txt", folder / "depth.txt", folder / "groundtruth.txt"
    rgb, depth = read_stamped_files(rgb_txt), read_stamped_files(depth_txt)
    to_depth = paired([t for t, _ in rgb], [t for t, _ in depth], (rgb_txt, depth_txt), options.max_time_diff)
    poses: dict[int, object] = {}
    if gt_txt.is_file():
        trajectory = read_pose_lines(gt_txt)
        if any(t is None for t, _ in trajectory):
            raise SceneError(f"{gt_txt}: every line needs a timestamp (timestamp tx ty tz qx qy qz qw)")
        stamps = [rgb[i][0] for i in to_depth]
        to_pose = paired(stamps, [t for t, _ in trajectory], (rgb_txt, gt_txt), options.max_time_diff)
        poses = {list(to_depth)[k]: trajectory[j][1] for k, j in to_pose.items()}
    elif options.require_poses:
        raise SceneError(f"{gt_txt}: missing (TUM poses: timestamp tx ty tz qx qy qz qw), or pass --estimate-poses")
    files = [
        FrameFiles(Path(rgb[i][1]).stem, folder / rgb[i][1], folder / depth[j][1], poses.get(i))
        for i, j in to_depth.items()
        if i in poses or not options.require_poses
    ]
    intrinsics = find_intrinsics(folder, options)
    return build_frames(files, intrinsics, format_depth_scale(options, DEPTH_SCALE), options, f"TUM frames in {folder}")


def is_tum(folder: Path) -> bool:
    return (folder / "rgb.txt").is_file() and (folder / "depth.txt").is_file()


register_format(
    SequenceFormat("tum", "rgb.txt, depth.txt, groundtruth.txt (depth 1/5000 m)", DEPTH_SCALE, is_tum, read_tum)
)
