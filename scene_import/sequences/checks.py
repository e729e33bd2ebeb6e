"""Building frames from a reader's file lists: subsampling by motion, size agreement, depth scale, frame count."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..errors import SceneError
from .frame import NO_READING, Frame, ReadOptions, image_size, read_image
from .intrinsics import Intrinsics

MIN_FRAMES = 3
DEPTH_RANGE_M = (0.1, 20.0)  # plausible median depth of an indoor frame
COMMON_SCALES = (1000.0, 5000.0, 4000.0, 10000.0, 100.0, 1.0)  # mm, TUM, ..., metres


@dataclass
class FrameFiles:
    """What a reader finds for one frame before any image is opened."""

    name: str
    color: Path
    depth: Path
    pose: np.ndarray | None = None


def motion(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation angle (deg) between two camera-to-world poses."""
    rel = np.linalg.inv(a) @ b
    cos = np.clip((np.trace(rel[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.linalg.norm(rel[:3, 3])), float(np.degrees(np.arccos(cos)))


def subsample(files: list[FrameFiles], options: ReadOptions) -> list[FrameFiles]:
    """Every ``--every``-th frame; else keyframes (moved >= min_translation or turned >= min_rotation_deg since
    the last kept one) where every pose is known; else all frames."""
    if options.every is not None:
        return files[:: options.every]
    if not files or any(f.pose is None for f in files):
        return files
    kept = [files[0]]
    for f in files[1:]:
        moved, turned = motion(kept[-1].pose, f.pose)
        if moved >= options.min_translation or turned >= options.min_rotation_deg:
            kept.append(f)
    return kept


def build_frames(
    files: list[FrameFiles], intrinsics: Intrinsics, depth_scale: float, options: ReadOptions, what: str
) -> list[Frame]:
    """Subsample, then read every kept frame's image headers (with a progress bar): all depth images share one
    size, all colour images one size; K is the depth image's (scaled from the colour's where calibrated there)."""
    if len(files) < MIN_FRAMES:
        raise SceneError(f"{what}: {len(files)} frame(s), a scan needs at least {MIN_FRAMES}")
    kept = subsample(files, options)
    frames: list[Frame] = []
    sizes: dict[str, tuple[tuple[int, int], str]] = {}
    for f in tqdm(kept, desc=f"reading {what}", unit="frame"):
        for kind, path in (("depth", f.depth), ("colour", f.color)):
            size = image_size(path, f"{kind} image of frame {f.name}")
            first = sizes.setdefault(kind, (size, f.name))
            if size != first[0]:
                raise SceneError(
                    f"{path}: frame {f.name}'s {kind} image is {size[0]}x{size[1]} px, frame {first[1]}'s is "
                    f"{first[0][0]}x{first[0][1]}: every frame of a sequence must have one size"
                )
        (w, h), color_size = sizes["depth"][0], sizes["colour"][0]
        K = intrinsics.for_image((w, h), color_size)
        frames.append(Frame(f.name, f.color, f.depth, K, w, h, depth_scale, f.pose))
    return frames


def check_frame_count(frames: list[Frame], folder: Path) -> None:
    if len(frames) < MIN_FRAMES:
        raise SceneError(
            f"{folder}: {len(frames)} frame(s) kept, a scan needs at least {MIN_FRAMES} (lower --every, or scan more)"
        )


def median_raw_depth(frame: Frame) -> float:
    raw = np.asarray(read_image(frame.depth, f"depth image of frame {frame.name}"), dtype=np.float64)
    valid = raw[(raw > 0) & (raw < NO_READING)]
    if valid.size == 0:
        raise SceneError(f"{frame.depth}: frame {frame.name}'s depth image holds no reading (all 0)")
    return float(np.median(valid))


def check_depth_scale(frames: list[Frame], samples: int = 5) -> None:
    """Refuse depth whose median valid reading, scaled, is outside ~0.1-20 m in any of a few frames spread over
    the sequence, naming the frame and a scale that would make sense."""
    lo, hi = DEPTH_RANGE_M
    for k in np.unique(np.linspace(0, len(frames) - 1, min(samples, len(frames))).round().astype(int)):
        frame = frames[k]
        raw = median_raw_depth(frame)
        metres = raw / frame.depth_scale
        if lo <= metres <= hi:
            continue
        fits = [s for s in COMMON_SCALES if 0.5 <= raw / s <= 8.0]
        hint = f"{fits[0]:g}" if fits else f"about {raw / 2.0:.3g} (for a 2 m median)"
        raise SceneError(
            f"{frame.depth}: depth in an unknown scale: frame {frame.name}'s median reading {raw:g} at depth scale "
            f"{frame.depth_scale:g} units/m is {metres:.3g} m, outside {lo:g}-{hi:g} m; pass --depth-scale {hint}"
        )


def colour_note(frames: list[Frame]) -> str | None:
    """What fusion does where colour and depth images differ in size (None where they agree)."""
    if not frames:
        return None
    cw, ch = image_size(frames[0].color, f"colour image of frame {frames[0].name}")
    if (cw, ch) == (frames[0].width, frames[0].height):
        return None
    return f"colour images ({cw}x{ch}) are resized to the depth images' {frames[0].width}x{frames[0].height} to fuse"
