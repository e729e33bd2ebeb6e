"""One RGB-D frame of a sequence, and the options a reader takes (intrinsics, depth scale, subsampling)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from ..errors import SceneError

NO_READING = 65535  # 16-bit depth value 7-Scenes and others write where the sensor saw nothing


@dataclass
class Frame:
    """An RGB-D frame: image files, the depth image's intrinsics and size, its depth scale and (maybe) its pose.

    ``pose`` is camera-to-world (4x4), OpenCV camera axes (x right, y down, z forward); None where unknown.
    """

    name: str
    color: Path
    depth: Path
    K: np.ndarray
    width: int
    height: int
    depth_scale: float
    pose: np.ndarray | None = None

    @property
    def extrinsic(self) -> np.ndarray:
        """World -> camera (4x4, OpenCV), the inverse of ``pose``."""
        if self.pose is None:
            raise SceneError(f"frame {self.name}: no pose (pass --estimate-poses, or give the sequence's poses)")
        return np.linalg.inv(self.pose)

    def depth_m(self) -> np.ndarray:
        """Depth in metres (float32, depth image size); 0 where there is no reading."""
        raw = np.asarray(read_image(self.depth, "depth image"), dtype=np.float64)
        if raw.ndim != 2:
            raise SceneError(f"{self.depth}: depth image has {raw.shape[2]} channels, expected one (16-bit PNG)")
        raw[raw >= NO_READING] = 0.0
        return (raw / self.depth_scale).astype(np.float32)

    def rgb(self) -> np.ndarray:
        """uint8 RGB at the depth image's size (a colour image of another size is resized to it)."""
        im = read_image(self.color, "colour image").convert("RGB")
        if im.size != (self.width, self.height):
            im = im.resize((self.width, self.height), Image.BILINEAR)
        return np.asarray(im)

    def to_dict(self) -> dict:
        """The frame as ``read_posed_frames`` gives it: K, width, height, world->camera extrinsic, paths."""
        return {
            "K": self.K,
            "width": self.width,
            "height": self.height,
            "extrinsic": self.extrinsic,
            "color": self.color,
            "depth": self.depth,
            "depth_scale": self.depth_scale,
        }


def read_image(path: Path, what: str) -> Image.Image:
    """An image file, loaded; SceneError naming it where it is missing or unreadable."""
    if not Path(path).is_file():
        raise SceneError(f"{path}: {what} missing")
    try:
        with Image.open(path) as im:
            im.load()
            return im.copy()
    except (OSError, ValueError) as exc:
        raise SceneError(f"{path}: not a readable {what} ({exc})") from exc


def image_size(path: Path, what: str) -> tuple[int, int]:
    """(width, height) of an image file from its header."""
    if not Path(path).is_file():
        raise SceneError(f"{path}: {what} missing")
    try:
        with Image.open(path) as im:
            return im.size
    except (OSError, ValueError) as exc:
        raise SceneError(f"{path}: not a readable {what} ({exc})") from exc


@dataclass
class ReadOptions:
    """What a user can tell a reader: intrinsics (a file, or fx fy cx cy), the depth scale, subsampling."""

    intrinsics: Path | None = None
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    depth_scale: float | None = None  # raw depth units per metre; None: the format's default
    every: int | None = None  # keep every N-th frame; None: keyframes by motion (all frames where poses are unknown)
    min_translation: float = 0.1  # keyframe rule: metres moved since the last kept frame
    min_rotation_deg: float = 10.0  # ... or degrees turned
    max_time_diff: float = 0.02  # TUM: seconds between associated rgb, depth and pose stamps
    require_poses: bool = True

    def given_intrinsics(self) -> np.ndarray | None:
        """K from --fx --fy --cx --cy, None where none is given; all four or none."""
        values = (self.fx, self.fy, self.cx, self.cy)
        if all(v is None for v in values):
            return None
        if any(v is None for v in values):
            raise SceneError("intrinsics: give all four of --fx --fy --cx --cy (pixels), or --intrinsics FILE")
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], dtype=np.float64)
