"""Camera poses from pycolmap structure from motion on the RGB frames, scaled to meters by the depth frames.

SIFT features, sequential matching (every pair when the sequence is short), incremental mapping with the
frames' known pinhole intrinsics held fixed; the metric scale is the median ratio of each keypoint's depth-map
depth to its SfM point's depth in that camera.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from astarnav_core.extras import require

from .errors import SceneError

EXHAUSTIVE_UP_TO = 60  # frames: match every pair up to this many, else sequential neighbours


class TooFewRegistered(SceneError):
    """SfM registered too few of the frames to make a scan of them."""


def check_one_camera(frames: list[dict]) -> np.ndarray:
    """The intrinsics shared by every frame (SfM here assumes one camera)."""
    K = np.asarray(frames[0]["K"], dtype=np.float64)
    for i, f in enumerate(frames):
        if not np.allclose(f["K"], K) or (f["width"], f["height"]) != (frames[0]["width"], frames[0]["height"]):
            raise SceneError(f"frame {i} ({f['color']}): intrinsics differ from frame 0's; SfM needs one camera")
    return K


def link_images(frames: list[dict], folder: Path) -> list[str]:
    """Symlink the colour images into ``folder`` as ``00000.png`` ...; their names in order."""
    names = []
    for i, f in enumerate(frames):
        name = f"{i:05d}{Path(f['color']).suffix.lower()}"
        os.symlink(Path(f["color"]).resolve(), folder / name)
        names.append(name)
    return names


def metric_scale(rec, frames: list[dict], index_of: dict[int, int]) -> float:
    """Median of depth-map depth over SfM depth at the keypoints of registered images that see a 3D point."""
    ratios = []
    for image_id in rec.reg_image_ids():
        image = rec.image(image_id)
        frame = frames[index_of[image_id]]
        depth = np.asarray(Image.open(frame["depth"]), dtype=np.float64) / frame.get("depth_scale", 1000.0)
        cam_from_world = np.asarray(image.cam_from_world().matrix())
        for p2d in image.get_observation_points2D():
            u, v = np.floor(p2d.xy).astype(int)
            if not (0 <= v < depth.shape[0] and 0 <= u < depth.shape[1]) or depth[v, u] <= 0:
                continue
            z = cam_from_world[:3, :3] @ rec.point3D(p2d.point3D_id).xyz + cam_from_world[:3, 3]
            if z[2] > 1e-6:
                ratios.append(depth[v, u] / z[2])
    if len(ratios) < 10:
        raise SceneError(f"SfM: only {len(ratios)} keypoints have a depth reading; cannot find the metric scale")
    return float(np.median(ratios))


def sfm_extrinsics(frames: list[dict], min_registered: float = 0.8) -> list[np.ndarray | None]:
    """World->camera extrinsics (meters) per frame, None where SfM left it out; TooFewRegistered below
    ``min_registered`` of the frames."""
    pycolmap = require("pycolmap", "scans", "estimating poses with SfM")

    K = check_one_camera(frames)
    pycolmap.logging.minloglevel = 2  # errors only: COLMAP's per-image log would bury the progress
    with tempfile.TemporaryDirectory(prefix="astarnav-sfm-") as tmp:
        work = Path(tmp)
        (work / "images").mkdir()
        names = link_images(frames, work / "images")
        db = work / "database.db"
        reader = pycolmap.ImageReaderOptions()
        reader.camera_model = "PINHOLE"
        reader.camera_params = ",".join(f"{x:.6f}" for x in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]))
        extraction = pycolmap.FeatureExtractionOptions()
        extraction.sift.peak_threshold = 0.004  # low-resolution frames: keep weaker blobs
        extraction.sift.first_octave = -1
        pycolmap.extract_features(
            db, work / "images", names, pycolmap.CameraMode.SINGLE, reader, extraction, device=pycolmap.Device.cpu
        )
        if len(frames) <= EXHAUSTIVE_UP_TO:
            pycolmap.match_exhaustive(db, device=pycolmap.Device.cpu)
        else:
            pycolmap.match_sequential(
                db, pairing_options=pycolmap.SequentialPairingOptions(overlap=10), device=pycolmap.Device.cpu
            )
        options = pycolmap.IncrementalPipelineOptions()
        options.ba_refine_focal_length = False
        options.ba_refine_principal_point = False
        options.ba_refine_extra_params = False
        options.min_num_matches = 10
        options.random_seed = 0
        (work / "sparse").mkdir()
        models = pycolmap.incremental_mapping(db, work / "images", work / "sparse", options)
        rec = max(models.values(), key=lambda r: r.num_reg_images()) if models else None
        registered = rec.num_reg_images() if rec else 0
        if registered < max(3, min_registered * len(frames)):
            raise TooFewRegistered(
                f"SfM registered {registered} of {len(frames)} frames (needs {min_registered:.0%}): too little texture"
                " or overlap; record closer frames or use --estimate-poses odometry"
            )
        index_of = {image_id: names.index(rec.image(image_id).name) for image_id in rec.reg_image_ids()}
        scale = metric_scale(rec, frames, index_of)
        out: list[np.ndarray | None] = [None] * len(frames)
        for image_id, i in index_of.items():
            ext = np.eye(4)
            ext[:3] = np.asarray(rec.image(image_id).cam_from_world().matrix())
            ext[:3, 3] *= scale
            out[i] = ext
    return out
