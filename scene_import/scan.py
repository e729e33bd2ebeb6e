"""RGB-D scans: render sweeps of a bundle with SAPIEN into a COLMAP model, and fuse COLMAP RGB-D with open3d TSDF.

A scan folder holds ``sparse/`` (a pycolmap text model: cameras, posed images), ``images/*.png`` (RGB) and
``depth/*.png`` (16-bit depth in millimetres, 0 = no reading), the layout COLMAP's dense workspace uses.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image
from tqdm import tqdm

from astarnav_core.atomic import atomic_dir
from astarnav_core.errors import AstarNavError
from astarnav_core.extras import require
from astarnav_core.paths import check_name

from .bundle import SceneBundle, write_bundle
from .errors import SceneError
from .navmap import NavMapConfig
from .texture import TEXTURE_SIZE, BakeReport, bake_vertex_colours

DEPTH_SCALE = 1000.0  # depth PNG units per meter


def scan_viewpoints(
    bundle: SceneBundle, spacing: float = 1.2, yaws: int = 12, pitches_deg: tuple[float, ...] = (0.0, 35.0)
) -> list[tuple[np.ndarray, float, float]]:
    """(xy, yaw, pitch) poses on a regular grid over the largest island, a full sweep at each."""
    nav = bundle.navmap
    step = max(1, int(round(spacing / nav.resolution)))
    cells = np.argwhere(nav.islands == nav.largest_island)
    keep = cells[(cells[:, 0] % step == 0) & (cells[:, 1] % step == 0)]
    if len(keep) == 0:
        keep = cells[:1]
    poses = []
    for xy in nav.cell_to_world(keep):
        for k in range(yaws):
            for p in pitches_deg:
                poses.append((xy, 2 * np.pi * k / yaws, np.deg2rad(p)))
    return poses


def write_scan(
    bundle: SceneBundle,
    out_dir: Path,
    width: int = 128,
    height: int = 128,
    spacing: float = 1.2,
    overwrite: bool = False,
) -> Path:
    """Render RGB-D sweeps of ``bundle`` and write images, depth maps and a posed COLMAP model (atomically)."""
    pycolmap = require("pycolmap", "scans", "writing a COLMAP model")

    from .sapien_scene import BundleViewer

    viewer = BundleViewer(bundle, width, height)
    cam = viewer.camera
    K = cam.intrinsic()
    poses = scan_viewpoints(bundle, spacing)
    with atomic_dir(Path(out_dir), "scan", overwrite=overwrite) as tmp:
        (tmp / "images").mkdir()
        (tmp / "depth").mkdir()
        (tmp / "sparse").mkdir()
        rec = pycolmap.Reconstruction()
        camera = pycolmap.Camera(
            model="PINHOLE", width=width, height=height, params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]], camera_id=1
        )
        rec.add_camera_with_trivial_rig(camera)
        for i, (xy, yaw, pitch) in enumerate(tqdm(poses, desc="scan: rendering sweeps", unit="view")):
            frame = viewer.view(xy, yaw, pitch)
            name = f"{i:05d}.png"
            Image.fromarray(frame.rgb).save(tmp / "images" / name)
            depth = frame.depth[..., 0].astype(np.float64)
            depth[depth >= cam.max_depth - 1e-3] = 0.0  # no reading (beyond range or sky)
            Image.fromarray((depth * DEPTH_SCALE).round().astype(np.uint16)).save(tmp / "depth" / name)
            ext = cam.extrinsic_cv()
            pose = pycolmap.Rigid3d(pycolmap.Rotation3d(ext[:3, :3]), ext[:3, 3])
            rec.add_image_with_trivial_frame(pycolmap.Image(name=name, camera_id=1, image_id=i + 1), pose)
        rec.write_text(str(tmp / "sparse"))
    return Path(out_dir)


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


def read_posed_frames(scan_dir: Path) -> list[dict]:
    """Posed RGB-D frames of a COLMAP folder: intrinsics, world->camera extrinsic, image and depth paths."""
    pycolmap = require("pycolmap", "scans", "reading a COLMAP model")

    scan_dir = Path(scan_dir)
    sparse = scan_dir / "sparse"
    model_dir = sparse if (sparse / "images.txt").exists() or (sparse / "images.bin").exists() else scan_dir
    if not ((model_dir / "images.txt").exists() or (model_dir / "images.bin").exists()):
        raise SceneError(f"{scan_dir}: no COLMAP model (expected sparse/images.txt or images.bin)")
    try:
        rec = pycolmap.Reconstruction(str(model_dir))
    except Exception as exc:
        raise SceneError(f"{model_dir}: cannot read COLMAP model ({exc})") from exc
    frames = []
    for image in rec.images.values():
        if not image.has_pose:
            continue
        cam = rec.cameras[image.camera_id]
        ext = np.eye(4)
        ext[:3] = np.asarray(image.cam_from_world().matrix())
        color, depth = scan_dir / "images" / image.name, scan_dir / "depth" / image.name
        for what, path in (("image", color), ("depth map", depth)):
            check_frame_file(path, what, image.name, (cam.width, cam.height))
        frames.append(
            {
                "K": np.asarray(cam.calibration_matrix()),
                "width": cam.width,
                "height": cam.height,
                "extrinsic": ext,
                "color": color,
                "depth": depth,
            }
        )
    if not frames:
        raise SceneError(f"{model_dir}: COLMAP model has no posed images")
    return frames


def fuse_tsdf(frames: list[dict], voxel: float = 0.03, max_depth: float = 8.0) -> trimesh.Trimesh:
    """Integrate posed RGB-D frames into an open3d TSDF volume and extract a triangle mesh."""
    o3d = require("open3d", "scans", "TSDF fusion of a scan")

    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=voxel, sdf_trunc=4 * voxel, color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8
    )
    for f in tqdm(frames, desc="fuse: TSDF integration", unit="frame"):
        color = o3d.io.read_image(str(f["color"]))
        depth = o3d.io.read_image(str(f["depth"]))
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            color, depth, depth_scale=DEPTH_SCALE, depth_trunc=max_depth, convert_rgb_to_intensity=False
        )
        K = f["K"]
        intr = o3d.camera.PinholeCameraIntrinsic(f["width"], f["height"], K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        volume.integrate(rgbd, intr, f["extrinsic"])
    mesh = volume.extract_triangle_mesh()
    if len(mesh.triangles) == 0:
        raise SceneError("TSDF fusion produced an empty mesh (are the depth maps in millimetres?)")
    tm = trimesh.Trimesh(
        np.asarray(mesh.vertices),
        np.asarray(mesh.triangles),
        vertex_colors=(np.asarray(mesh.vertex_colors) * 255).astype(np.uint8),
        process=False,
    )
    return orient_up(tm)


def orient_up(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Flip the winding if the lowest large horizontal surface (the floor) faces down."""
    n = mesh.face_normals[:, 2]
    z = mesh.triangles_center[:, 2]
    low = z < np.percentile(z, 10) + 0.1
    if mesh.area_faces[low & (n < -0.9)].sum() > mesh.area_faces[low & (n > 0.9)].sum():
        mesh.invert()
    return mesh


def lit_colours_table() -> np.ndarray | None:
    """The delighting table for a scan's (already lit) colours; None where nothing can render to measure it."""
    from .delight import delight_table

    try:
        return delight_table()
    except AstarNavError:
        return None


def fuse_scan(
    scan_dir: Path,
    name: str,
    data_root: str | Path | None = None,
    voxel: float = 0.03,
    overwrite: bool = False,
    config: NavMapConfig = NavMapConfig(),
    extra_source: dict | None = None,
    texture_size: int = TEXTURE_SIZE,
    estimate_poses: str | None = None,
) -> SceneBundle:
    """Fuse a COLMAP RGB-D folder into a mesh, bake its vertex colours into a texture (``texture_size`` 0:
    no texture) and write it as a bundle (source kind ``scan``; ``source.texture`` says what was baked).
    ``estimate_poses`` (``odometry`` or ``sfm``): the folder has frames without poses; estimate them."""
    check_name(name)
    if not (isinstance(voxel, (int, float)) and math.isfinite(voxel) and voxel > 0):
        raise SceneError(f"TSDF voxel size {voxel!r}: must be a positive number of meters (e.g. 0.03)")
    if estimate_poses:
        from .pose_estimation import estimated_frames

        frames = estimated_frames(scan_dir, estimate_poses)
        extra_source = {**(extra_source or {}), "poses": f"estimated ({estimate_poses})"}
    else:
        frames = read_posed_frames(scan_dir)
    mesh = fuse_tsdf(frames, voxel)
    if texture_size > 0:
        mesh, report = bake_vertex_colours(mesh, texture_size, lit_colours_table())
    else:
        report = BakeReport(False, "texture baking off (--texture-size 0): the scan renders grey")
    scene = trimesh.Scene(mesh)
    source = {"kind": "scan", "path": str(Path(scan_dir).resolve()), "frames": len(frames), "voxel": voxel}
    source["texture"] = report.to_dict()
    source.update(extra_source or {})
    return write_bundle(
        name, scene, source, data_root=data_root, config=config, overwrite=overwrite, extra={"up": "z", "scale": 1.0}
    )


def scan_bundle(
    bundle: SceneBundle,
    name: str | None = None,
    data_root: str | Path | None = None,
    width: int = 128,
    height: int = 128,
    spacing: float = 1.2,
    overwrite: bool = False,
    texture_size: int = TEXTURE_SIZE,
    voxel: float = 0.03,
) -> SceneBundle:
    """A scanned twin: render sweeps of ``bundle``, write the COLMAP model beside it, fuse it into a new bundle."""
    name = name or f"{bundle.name}-scan"
    scan_dir = write_scan(bundle, bundle.path / "scan", width, height, spacing, overwrite=True)
    return fuse_scan(
        scan_dir,
        name,
        data_root=data_root,
        voxel=voxel,
        overwrite=overwrite,
        extra_source={"twin_of": bundle.name},
        texture_size=texture_size,
    )
