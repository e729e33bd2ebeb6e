"""Write RGB-D frames as a sequence in one of the formats the readers take (COLMAP, TUM, 7-Scenes, Redwood,
plain): what ``benchmark scenes scan --format`` writes, and how tests make sequences to read back."""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from astarnav_core.atomic import atomic_dir

from ..errors import SceneError
from .poses import pose_to_tum

TUM_START = 1305031102.0  # a TUM-like epoch second for the first frame
TUM_RATE = 30.0


@dataclass
class RenderedFrame:
    """A frame to write: uint8 RGB (H, W, 3), depth metres (H, W; 0 = no reading), 3x3 K, camera-to-world."""

    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray
    pose: np.ndarray


def save_depth(path: Path, depth_m: np.ndarray, scale: float, missing: int = 0) -> None:
    """16-bit depth PNG at ``scale`` units per metre; ``missing`` where there is no reading."""
    raw = np.clip(np.round(depth_m * scale), 0, 65534).astype(np.uint16)
    raw[depth_m <= 0] = missing
    Image.fromarray(raw).save(path)


def save_rgb(path: Path, rgb: np.ndarray, color_scale: int = 1) -> None:
    """The RGB image, upscaled ``color_scale`` times (a colour camera of a higher resolution than the depth's)."""
    im = Image.fromarray(rgb)
    if color_scale != 1:
        im = im.resize((im.width * color_scale, im.height * color_scale), Image.NEAREST)
    im.save(path)


def matrix_text(m: np.ndarray) -> str:
    return "\n".join(" ".join(f"{v:.9g}" for v in row) for row in m) + "\n"


def intrinsics_dict(K: np.ndarray, width: int, height: int) -> dict:
    return {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "width": width, "height": height}


def write_image_folders(
    frames: Iterable[RenderedFrame], out: Path, color_dir: str, digits: int, color_scale: int
) -> tuple[list[np.ndarray], np.ndarray, tuple[int, int]]:
    """Each frame's RGB into ``out/color_dir`` and its depth (mm) into ``out/depth``, named by index with ``digits``
    digits; returns the poses, the last K and the depth size (h, w)."""
    (out / color_dir).mkdir()
    (out / "depth").mkdir()
    poses = []
    for i, f in enumerate(frames):
        save_rgb(out / color_dir / f"{i:0{digits}d}.png", f.rgb, color_scale)
        save_depth(out / "depth" / f"{i:0{digits}d}.png", f.depth, 1000.0)
        poses.append(f.pose)
        K, size = f.K, f.depth.shape
    return poses, K, size


def write_tum(frames: Iterator[RenderedFrame], out: Path, color_scale: int) -> None:
    """``rgb/`` and ``depth/`` named by timestamp, rgb.txt / depth.txt / groundtruth.txt (stamps a few ms apart,
    as a real sensor's are), camera.yaml; depth at 5000 units per metre."""
    (out / "rgb").mkdir()
    (out / "depth").mkdir()
    rgb_lines, depth_lines, gt_lines = ["# color images"], ["# depth maps"], ["# timestamp tx ty tz qx qy qz qw"]
    for i, f in enumerate(frames):
        t = TUM_START + i / TUM_RATE
        save_rgb(out / "rgb" / f"{t:.6f}.png", f.rgb, color_scale)
        save_depth(out / "depth" / f"{t + 0.004:.6f}.png", f.depth, 5000.0)
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        depth_lines.append(f"{t + 0.004:.6f} depth/{t + 0.004:.6f}.png")
        gt_lines.append(f"{t - 0.003:.4f} " + " ".join(f"{v:.7f}" for v in pose_to_tum(f.pose)))
        K, (h, w) = f.K, f.depth.shape
    for name, lines in (("rgb.txt", rgb_lines), ("depth.txt", depth_lines), ("groundtruth.txt", gt_lines)):
        (out / name).write_text("\n".join(lines) + "\n")
    (out / "camera.yaml").write_text("".join(f"{k}: {v}\n" for k, v in intrinsics_dict(K, w, h).items()))


def write_seven_scenes(frames: Iterator[RenderedFrame], out: Path, color_scale: int, sequences: int = 2) -> None:
    """``seq-XX/frame-XXXXXX.{color.png,depth.png,pose.txt}`` (depth mm, 65535 = no reading), frames dealt to
    ``sequences`` folders in turn, ``camera-intrinsics.txt`` at the top."""
    counts = [0] * sequences
    for i, f in enumerate(frames):
        seq = out / f"seq-{i % sequences + 1:02d}"
        seq.mkdir(exist_ok=True)
        stem = f"frame-{counts[i % sequences]:06d}"
        counts[i % sequences] += 1
        save_rgb(seq / f"{stem}.color.png", f.rgb, color_scale)
        save_depth(seq / f"{stem}.depth.png", f.depth, 1000.0, missing=65535)
        (seq / f"{stem}.pose.txt").write_text(matrix_text(f.pose))
        K = f.K
    (out / "camera-intrinsics.txt").write_text(matrix_text(K))


def write_redwood(frames: Iterator[RenderedFrame], out: Path, color_scale: int) -> None:
    """``color/`` and ``depth/`` (mm), ``trajectory.log`` and open3d's ``camera_intrinsic.json``."""
    poses, K, (h, w) = write_image_folders(frames, out, "color", 6, color_scale)
    log = "".join(f"{i} {i} {len(poses)}\n" + matrix_text(pose) for i, pose in enumerate(poses))
    (out / "trajectory.log").write_text(log)
    intrinsic = {"width": w, "height": h, "intrinsic_matrix": K.T.reshape(-1).tolist()}  # column-major
    (out / "camera_intrinsic.json").write_text(json.dumps(intrinsic, indent=1))


def write_plain(frames: Iterator[RenderedFrame], out: Path, color_scale: int) -> None:
    """``rgb/`` and ``depth/`` (mm), ``poses.txt`` (a flattened 4x4 a line), ``intrinsics.json`` of the colour."""
    poses, K, (h, w) = write_image_folders(frames, out, "rgb", 5, color_scale)
    lines = [" ".join(f"{v:.9g}" for v in pose.reshape(-1)) for pose in poses]
    (out / "poses.txt").write_text("\n".join(lines) + "\n")
    colour_K = np.diag([color_scale, color_scale, 1.0]) @ K
    (out / "intrinsics.json").write_text(json.dumps(intrinsics_dict(colour_K, w * color_scale, h * color_scale)))


def write_colmap(frames: Iterator[RenderedFrame], out: Path, color_scale: int) -> None:
    """COLMAP's dense workspace: ``images/``, ``depth/`` (mm) and a posed text model in ``sparse/``."""
    from astarnav_core.extras import require

    pycolmap = require("pycolmap", "scans", "writing a COLMAP model")
    if color_scale != 1:
        raise SceneError("a COLMAP workspace holds one image size: colour and depth at the same resolution")
    for sub in ("images", "depth", "sparse"):
        (out / sub).mkdir()
    rec = pycolmap.Reconstruction()
    for i, f in enumerate(frames):
        if i == 0:
            h, w = f.depth.shape
            K = f.K
            params = [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
            camera = pycolmap.Camera(model="PINHOLE", width=w, height=h, params=params, camera_id=1)
            rec.add_camera_with_trivial_rig(camera)
        name = f"{i:05d}.png"
        save_rgb(out / "images" / name, f.rgb)
        save_depth(out / "depth" / name, f.depth, 1000.0)
        ext = np.linalg.inv(f.pose)
        pose = pycolmap.Rigid3d(pycolmap.Rotation3d(ext[:3, :3]), ext[:3, 3])
        rec.add_image_with_trivial_frame(pycolmap.Image(name=name, camera_id=1, image_id=i + 1), pose)
    rec.write_text(str(out / "sparse"))


WRITERS: dict[str, Callable[[Iterator[RenderedFrame], Path, int], None]] = {
    "colmap": write_colmap,
    "tum": write_tum,
    "7scenes": write_seven_scenes,
    "redwood": write_redwood,
    "plain": write_plain,
}


def write_sequence(
    frames: Iterable[RenderedFrame],
    out_dir: Path,
    fmt: str = "colmap",
    overwrite: bool = False,
    color_scale: int = 1,
    total: int | None = None,
) -> Path:
    """Write ``frames`` (rendered lazily where an iterator) as a ``fmt`` sequence in ``out_dir``, atomically."""
    if fmt not in WRITERS:
        raise SceneError(f"cannot write sequence format {fmt!r}; known: {', '.join(WRITERS)}")
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise SceneError(f"{out_dir}: no frames to write")
    with atomic_dir(Path(out_dir), "scan", overwrite=overwrite) as tmp:
        bar = tqdm(itertools.chain([first], frames), total=total, desc=f"scan: writing {fmt} frames", unit="frame")
        WRITERS[fmt](iter(bar), tmp, color_scale)
    return Path(out_dir)
