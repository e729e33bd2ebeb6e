"""RGB-D sequences in the common formats (TUM, 7-Scenes/3DMatch, Redwood/open3d, plain poses.txt, COLMAP), read
into posed ``Frame``s for TSDF fusion: ``read_frames(folder, fmt=None, options)``, ``detect_format(folder)``."""

from __future__ import annotations

from . import colmap, plain, redwood, seven_scenes, tum  # noqa: F401  (each registers its format)
from .checks import colour_note
from .frame import Frame, ReadOptions
from .registry import SEQUENCE_FORMATS, SequenceFormat, detect_format, read_frames

__all__ = ["SEQUENCE_FORMATS", "Frame", "ReadOptions", "SequenceFormat", "colour_note", "detect_format", "read_frames"]
