"""The sequence formats by name, detection from a folder's files, and ``read_frames`` (read, subsample, check)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from astarnav_core.registry import Registry

from ..errors import SceneError
from .checks import check_depth_scale, check_frame_count
from .frame import Frame, ReadOptions


@dataclass(frozen=True)
class SequenceFormat:
    """A reader: ``detect(folder)`` says whether a folder looks like this format, ``read`` gives its frames."""

    name: str
    files: str  # what the folder holds, for errors and docs
    depth_scale: float  # the format's raw depth units per metre
    detect: Callable[[Path], bool]
    read: Callable[[Path, ReadOptions], list[Frame]]
    priority: int = 50  # detection tries lower numbers first: folders that match several formats go to the specific one


SEQUENCE_FORMATS: Registry[SequenceFormat] = Registry("sequence format", "astar_nav_bench.sequences", SceneError)


def register_format(fmt: SequenceFormat) -> SequenceFormat:
    return SEQUENCE_FORMATS.add(fmt.name, fmt)


def detect_format(folder: Path) -> str:
    """The first registered format whose files ``folder`` holds; SceneError listing what each format needs."""
    folder = Path(folder)
    formats = sorted((SEQUENCE_FORMATS.get(n) for n in SEQUENCE_FORMATS.names()), key=lambda f: f.priority)
    for fmt in formats:
        if fmt.detect(folder):
            return fmt.name
    expected = "; ".join(f"{n}: {SEQUENCE_FORMATS.get(n).files}" for n in SEQUENCE_FORMATS.names())
    raise SceneError(f"{folder}: not a known RGB-D sequence (expected one of {expected}); or pass --format")


def read_frames(folder: Path, fmt: str | None = None, options: ReadOptions | None = None) -> list[Frame]:
    """The frames of the sequence in ``folder`` (format ``fmt``, detected where None), subsampled and checked:
    at least 3 frames, sizes that agree, depth in metres after scaling, poses unless ``require_poses`` is off."""
    folder = Path(folder)
    options = options or ReadOptions()
    if not folder.is_dir():
        raise SceneError(f"{folder}: scan folder not found")
    name = fmt or detect_format(folder)
    frames = SEQUENCE_FORMATS.get(name).read(folder, options)
    if options.require_poses:
        unposed = [f.name for f in frames if f.pose is None]
        if unposed:
            raise SceneError(
                f"{folder}: {len(unposed)} of {len(frames)} frames have no pose (first: {unposed[0]}); "
                "give the poses, or pass --estimate-poses"
            )
    check_frame_count(frames, folder)
    check_depth_scale(frames)
    return frames


def format_depth_scale(options: ReadOptions, default: float) -> float:
    """``--depth-scale`` where given, else the format's default."""
    return float(options.depth_scale) if options.depth_scale is not None else default
