"""RGB-D scans: render sweeps of a bundle with SAPIEN into a COLMAP model, and fuse RGB-D sequences (COLMAP,
TUM, 7-Scenes, Redwood, plain poses: ``scene_import.sequences``) with open3d TSDF into a levelled bundle.

A COLMAP scan folder holds ``sparse/`` (a pycolmap text model: cameras, posed images), ``images/*.png`` (RGB) and
``depth/*.png`` (16-bit depth in millimetres, 0 = no reading), the layout COLMAP's dense workspace uses.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np
import trimesh
from tqdm import tqdm

from astarnav_core.errors import AstarNavError
from astarnav_core.extras import require
from astarnav_core.paths import check_name

from .bundle import SceneBundle, write_bundle
from .errors import SceneError
from .level import cameras_up, level_mesh
from .navmap import NavMap, NavMapConfig, compute_navmap
from .sequences.frame import Frame, ReadOptions
from .sequences.writers import RenderedFrame, write_sequence
from .texture import TEXTURE_SIZE, BakeReport, bake_vertex_colours

MIN_SCAN_FLOOR_M2 = 2.0  # a fused scan's largest navigable island: room for PointNav episodes of a few metres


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


def render_viewpoints(
    bundle: SceneBundle, viewpoints: Iterable[tuple[np.ndarray, float, float]], width: int = 128, height: int = 128
) -> Iterator[RenderedFrame]:
    """Frames of ``bundle`` from (xy, yaw, pitch) viewpoints rendered with SAPIEN, one at a time (depth 0 beyond
    range or sky; pose camera-to-world)."""
    from .sapien_scene import BundleViewer

    viewer = BundleViewer(bundle, width, height)
    cam = viewer.camera
    K = cam.intrinsic()
    for xy, yaw, pitch in viewpoints:
        frame = viewer.view(xy, yaw, pitch)
        depth = frame.depth[..., 0].astype(np.float64)
        depth[depth >= cam.max_depth - 1e-3] = 0.0
        yield RenderedFrame(frame.rgb, depth, K, np.linalg.inv(cam.extrinsic_cv()))


def render_scan(
    bundle: SceneBundle, width: int = 128, height: int = 128, spacing: float = 1.2
) -> Iterator[RenderedFrame]:
    """RGB-D sweeps of ``bundle`` rendered with SAPIEN, one frame at a time (depth 0 beyond range or sky)."""
    return render_viewpoints(bundle, scan_viewpoints(bundle, spacing), width, height)


def write_scan(
    bundle: SceneBundle,
    out_dir: Path,
    width: int = 128,
    height: int = 128,
    spacing: float = 1.2,
    overwrite: bool = False,
    fmt: str = "colmap",
) -> Path:
    """Render RGB-D sweeps of ``bundle`` and write them as a ``fmt`` sequence (default a posed COLMAP model),
    atomically."""
    if fmt == "colmap":
        require("pycolmap", "scans", "writing a COLMAP model")
    frames = render_scan(bundle, width, height, spacing)
    total = len(scan_viewpoints(bundle, spacing))
    return write_sequence(frames, Path(out_dir), fmt, overwrite=overwrite, total=total)


def read_posed_frames(scan_dir: Path) -> list[dict]:
    """Posed RGB-D frames of a COLMAP folder as dicts: intrinsics, world->camera extrinsic, image and depth paths
    (the ``colmap`` reader of ``scene_import.sequences``)."""
    from .sequences import read_frames

    return [f.to_dict() for f in read_frames(Path(scan_dir), "colmap")]


def fuse_tsdf(frames: list[Frame], voxel: float = 0.03, max_depth: float = 8.0) -> trimesh.Trimesh:
    """Integrate posed RGB-D frames into an open3d TSDF volume and extract a triangle mesh (in the poses' frame)."""
    o3d = require("open3d", "scans", "TSDF fusion of a scan")

    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=voxel, sdf_trunc=4 * voxel, color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8
    )
    for f in tqdm(frames, desc="fuse: TSDF integration", unit="frame"):
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            o3d.geometry.Image(np.ascontiguousarray(f.rgb())),
            o3d.geometry.Image(np.ascontiguousarray(f.depth_m())),
            depth_scale=1.0,
            depth_trunc=max_depth,
            convert_rgb_to_intensity=False,
        )
        K = f.K
        intr = o3d.camera.PinholeCameraIntrinsic(f.width, f.height, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        volume.integrate(rgbd, intr, f.extrinsic)
    mesh = volume.extract_triangle_mesh()
    if len(mesh.triangles) == 0:
        raise SceneError("TSDF fusion produced an empty mesh (check the depth scale and the poses)")
    return trimesh.Trimesh(
        np.asarray(mesh.vertices),
        np.asarray(mesh.triangles),
        vertex_colors=(np.asarray(mesh.vertex_colors) * 255).astype(np.uint8),
        process=False,
    )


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


def check_scan_floor(navmap: NavMap, min_m2: float = MIN_SCAN_FLOOR_M2) -> None:
    """Refuse a fused scan whose largest navigable island is under ``min_m2``, with the area found."""
    if navmap.largest_area_m2 < min_m2:
        raise SceneError(
            f"the scan covers too little floor to navigate: its largest navigable area is "
            f"{navmap.largest_area_m2:.2f} m^2 (of {navmap.area_m2:.2f} m^2 in all), a scan needs {min_m2:g} m^2; "
            "scan more of the floor (or check the depth scale, the poses and --up)"
        )


def fuse_scan(
    scan_dir: Path,
    name: str,
    data_root: str | Path | None = None,
    voxel: float = 0.03,
    overwrite: bool = False,
    config: NavMapConfig = NavMapConfig(),
    extra_source: dict | None = None,
    texture_size: int = TEXTURE_SIZE,
    fmt: str | None = None,
    options: ReadOptions | None = None,
    up: str = "auto",
    estimate_poses: Callable[[list[Frame]], list[Frame]] | None = None,
) -> SceneBundle:
    """Fuse an RGB-D sequence (format ``fmt``, detected where None) into a mesh, level it (``up`` auto: from its
    floor plane; else the named axis turned to +z), refuse it where it covers too little floor, bake its vertex
    colours into a texture (``texture_size`` 0: no texture) and write it as a bundle (source kind ``scan``).
    ``estimate_poses`` fills the frames' poses where the sequence has none."""
    check_name(name)
    if not (isinstance(voxel, (int, float)) and math.isfinite(voxel) and voxel > 0):
        raise SceneError(f"TSDF voxel size {voxel!r}: must be a positive number of meters (e.g. 0.03)")
    from .sequences import colour_note, detect_format, read_frames

    fmt = fmt or detect_format(Path(scan_dir))
    frames = read_frames(scan_dir, fmt, options)
    if estimate_poses is not None:
        frames = estimate_poses(frames)
    frames = [f for f in frames if f.pose is not None]
    mesh, levelling = level_mesh(fuse_tsdf(frames, voxel), up, cameras_up([f.pose for f in frames]))
    mesh = orient_up(mesh)
    navmap = compute_navmap(mesh, config)
    check_scan_floor(navmap)
    if texture_size > 0:
        mesh, report = bake_vertex_colours(mesh, texture_size, lit_colours_table())
    else:
        report = BakeReport(False, "texture baking off (--texture-size 0): the scan renders grey")
    source = {"kind": "scan", "path": str(Path(scan_dir).resolve()), "format": fmt, "frames": len(frames)}
    source.update(voxel=voxel, levelling=levelling.to_dict(), texture=report.to_dict())
    notes = [n for n in [colour_note(frames)] if n]
    if notes:
        source["notes"] = notes
    source.update(extra_source or {})
    return write_bundle(
        name,
        trimesh.Scene(mesh),
        source,
        data_root=data_root,
        config=config,
        overwrite=overwrite,
        extra={"up": "z", "scale": 1.0},
        navmap=navmap,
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
    fmt: str = "colmap",
) -> SceneBundle:
    """A scanned twin: render sweeps of ``bundle``, write them beside it as a ``fmt`` sequence (default a COLMAP
    model), fuse that into a new bundle."""
    name = name or f"{bundle.name}-scan"
    scan_dir = write_scan(bundle, bundle.path / "scan", width, height, spacing, overwrite=True, fmt=fmt)
    return fuse_scan(
        scan_dir,
        name,
        data_root=data_root,
        voxel=voxel,
        overwrite=overwrite,
        extra_source={"twin_of": bundle.name},
        texture_size=texture_size,
        fmt=fmt,
    )
