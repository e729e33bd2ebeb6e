"""COLMAP's dense workspace: ``sparse/`` (a posed model, text or binary), ``images/`` (RGB), ``depth/`` (16-bit
PNG, millimetres), one depth map per image under the image's name. What ``benchmark scenes scan`` writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from astarnav_core.extras import require

from ..errors import SceneError
from .checks import FrameFiles, subsample
from .frame import Frame, ReadOptions
from .registry import SequenceFormat, format_depth_scale, register_format

DEPTH_SCALE = 1000.0


def model_dir(folder: Path) -> Path | None:
    """Where the COLMAP model of a workspace is (``sparse/`` or the folder itself); None where there is none."""
    for d in (folder / "sparse", folder):
        if (d / "images.txt").exists() or (d / "images.bin").exists():
            return d
    return None


def check_frame_file(path: Path, what: str, image_name: str, size: tuple[int, int]) -> None:
    """Raise SceneError unless ``path`` is a readable image of the COLMAP camera's ``size`` (width, height)."""
    if not path.is_file():
        raise SceneError(f"{path}: {what} missing for COLMAP image {image_name}")
    try:
        with Image.open(path) as im:
            found = im.size
    except (OSError, ValueError) as exc:
        raise SceneError(f"{path}: not a readable {what} ({exc})") from exc
    if tuple(found) != tuple(size):
        raise SceneError(f"{path}: {what} is {found[0]}x{found[1]} px, its COLMAP camera is {size[0]}x{size[1]}")


def read_colmap(folder: Path, options: ReadOptions) -> list[Frame]:
    """Every image of the model with a pose (unposed ones too where poses are not required), in name order."""
    pycolmap = require("pycolmap", "scans", "reading a COLMAP model")
    where = model_dir(folder)
    if where is None:
        raise SceneError(f"{folder}: no COLMAP model (expected sparse/images.txt or images.bin)")
    try:
        rec = pycolmap.Reconstruction(str(where))
    except Exception as exc:
        raise SceneError(f"{where}: cannot read COLMAP model ({exc})") from exc
    images = sorted(rec.images.values(), key=lambda im: im.name)
    files, cameras = [], {}
    for image in images:
        if not image.has_pose and options.require_poses:
            continue
        pose = None
        if image.has_pose:
            pose = np.eye(4)
            pose[:3] = np.asarray(image.cam_from_world().inverse().matrix())
        files.append(FrameFiles(image.name, folder / "images" / image.name, folder / "depth" / image.name, pose))
        cameras[image.name] = rec.cameras[image.camera_id]
    if not files:
        raise SceneError(f"{where}: COLMAP model has no posed images")
    scale = format_depth_scale(options, DEPTH_SCALE)
    frames = []
    for f in tqdm(subsample(files, options), desc=f"reading COLMAP frames in {folder}", unit="frame"):
        cam = cameras[f.name]
        for what, path in (("image", f.color), ("depth map", f.depth)):
            check_frame_file(path, what, f.name, (cam.width, cam.height))
        K = np.asarray(cam.calibration_matrix())
        frames.append(Frame(f.name, f.color, f.depth, K, cam.width, cam.height, scale, f.pose))
    return frames


def is_colmap(folder: Path) -> bool:
    """A model, or a ``sparse/`` folder (whose missing model the reader then names)."""
    return model_dir(folder) is not None or (folder / "sparse").is_dir()


register_format(
    SequenceFormat("colmap", "sparse/ (COLMAP model), images/, depth/ (mm)", DEPTH_SCALE, is_colmap, read_colmap, 10)
)
