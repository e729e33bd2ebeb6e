"""Colour for fused scans and imported meshes: bake per-vertex colours into a PBR base-colour texture.

SAPIEN ignores vertex colours but honours a glTF PBR ``baseColorTexture`` with UVs, so a TSDF mesh or an
imported scan (coloured per vertex: a Replica-style PLY, glTF ``COLOR_0``) renders grey unless its colours are
baked: open3d's tensor API unwraps the mesh (``compute_uvatlas``, UVAtlas iso-charts) and rasterises the vertex
colours into the atlas (``bake_vertex_attr_textures``). UVAtlas is randomised: two bakes of one mesh differ in
their bytes (not in what they render).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from PIL import Image

from astarnav_core.extras import require

from .errors import SceneError

TEXTURE_SIZE = 2048  # texels per side: ~1 cm per texel on a 10 x 10 m home's ~350 m^2 of surface
FACES_PER_PARTITION = 2_000  # UVAtlas unwraps partitions this size in parallel: far faster than one big one
COLOURS = ("lit", "base")  # vertex colours that are photographs (scans) or base colours (albedo)


@dataclass(frozen=True)
class BakeReport:
    """What baking did: ``baked`` False when the mesh had no vertex colours (nothing changed)."""

    baked: bool
    message: str
    size: int = 0
    charts: int = 0

    def to_dict(self) -> dict:
        return {"baked": self.baked, "size": self.size, "charts": self.charts, "message": self.message}


def has_uv_texture(mesh: trimesh.Trimesh) -> bool:
    """Whether the mesh has UVs and a material with an image (what SAPIEN renders in colour)."""
    visual = mesh.visual
    if not isinstance(visual, trimesh.visual.TextureVisuals) or visual.uv is None or visual.material is None:
        return False
    image = getattr(visual.material, "baseColorTexture", None) or getattr(visual.material, "image", None)
    return image is not None


def vertex_colours(mesh: trimesh.Trimesh) -> np.ndarray | None:
    """(n_vertices, 3+) uint8 per-vertex colours of a mesh without a UV texture (None if it has none or has a
    UV texture): trimesh ``ColorVisuals`` of kind ``vertex``, or glTF ``COLOR_0`` beside an untextured material."""
    visual = mesh.visual
    if isinstance(visual, trimesh.visual.ColorVisuals):
        return np.asarray(visual.vertex_colors) if visual.kind == "vertex" else None
    if isinstance(visual, trimesh.visual.TextureVisuals) and not has_uv_texture(mesh):
        colours = visual.vertex_attributes.get("color")
        if colours is not None and len(colours) == len(mesh.vertices):
            return to_uint8(np.asarray(colours))
    return None


def to_uint8(colours: np.ndarray) -> np.ndarray:
    """Colours as uint8 0-255 (glTF ``COLOR_0`` may be floats 0-1 or normalised integers)."""
    if np.issubdtype(colours.dtype, np.floating):
        return (np.clip(colours, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)
    if colours.dtype == np.uint16:
        return (colours // 257).astype(np.uint8)
    return colours.astype(np.uint8)


def linear_to_srgb(colours: np.ndarray) -> np.ndarray:
    """uint8 linear colours (glTF ``COLOR_0``, ``baseColorFactor``) as the uint8 sRGB values a texture holds."""
    c = np.asarray(colours, dtype=np.float64) / 255.0
    srgb = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return (np.clip(srgb, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)


def has_vertex_colours(mesh: trimesh.Trimesh) -> bool:
    """Whether the mesh carries per-vertex colours and no UV texture (``vertex_colours``)."""
    return vertex_colours(mesh) is not None


def cut_non_manifold_edges(mesh: trimesh.Trimesh, colours: np.ndarray) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The mesh with its vertices split between the face-connected patches they join, and their colours.

    UVAtlas refuses non-manifold meshes; an exported scene's parts touch along edges three or more faces share.
    Faces stay joined across edges exactly two faces share (trimesh ``face_adjacency``), so nothing moves."""
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    keys = labels[:, None].astype(np.int64) * len(mesh.vertices) + np.asarray(mesh.faces)
    unique, inverse = np.unique(keys.ravel(), return_inverse=True)
    source = unique % len(mesh.vertices)
    cut = trimesh.Trimesh(mesh.vertices[source], inverse.reshape(-1, 3), process=False)
    return cut, colours[source]


def bake_vertex_colours(
    mesh: trimesh.Trimesh, size: int = TEXTURE_SIZE, table: np.ndarray | None = None
) -> tuple[trimesh.Trimesh, BakeReport]:
    """A copy of ``mesh`` whose vertex colours are a ``size`` x ``size`` PBR base-colour texture.

    ``table`` (256,) maps each colour value first (``delight.delight_table``: colours that are already lit).
    A mesh without vertex colours comes back as it is, with a report that says so.
    """
    found = vertex_colours(mesh)
    if found is None:
        return mesh, BakeReport(False, "the mesh has no vertex colours: no texture baked (it renders grey)")
    o3d = require("open3d", "scans", "baking a texture")

    mesh, found = cut_non_manifold_edges(mesh, found)
    rgb = found[:, :3]
    colours = (rgb if table is None else np.asarray(table)[rgb]).astype(np.float32) / 255.0
    t = o3d.t.geometry.TriangleMesh()
    t.vertex.positions = o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32))
    t.triangle.indices = o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.int64))
    t.vertex.colors = o3d.core.Tensor(colours)
    partitions = max(1, len(mesh.faces) // FACES_PER_PARTITION)
    _stretch, charts, _parts = t.compute_uvatlas(size=size, parallel_partitions=partitions)
    texels = t.bake_vertex_attr_textures(size, {"colors"}, update_material=False)["colors"].numpy()
    image = Image.fromarray((np.clip(texels, 0.0, 1.0) * 255 + 0.5).astype(np.uint8))
    uv = t.triangle.texture_uvs.numpy().reshape(-1, 2).astype(np.float64)  # trimesh's convention already
    material = trimesh.visual.material.PBRMaterial(
        baseColorFactor=[255, 255, 255, 255], baseColorTexture=image, metallicFactor=0.0, roughnessFactor=0.9
    )
    corners = np.asarray(mesh.vertices)[np.asarray(mesh.faces)].reshape(-1, 3)
    out = trimesh.Trimesh(
        corners,
        np.arange(len(corners)).reshape(-1, 3),
        visual=trimesh.visual.TextureVisuals(uv=uv, material=material),
        process=False,
    )
    out.merge_vertices()  # corners with the same position and uv become one vertex again
    message = f"baked the vertex colours into a {size}x{size} base-colour texture ({charts} UV charts)"
    if table is not None:
        message += ", compensated for the renderer's lighting"
    return out, BakeReport(True, message, size, int(charts))


def scene_meshes(scene: trimesh.Scene) -> list[trimesh.Trimesh]:
    """The scene's triangle meshes in its world frame (points and lines left out)."""
    return [m for m in scene.dump() if isinstance(m, trimesh.Trimesh) and len(m.faces)]


def count_label(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "es")


def bake_scene_colours(
    scene: trimesh.Scene, size: int = TEXTURE_SIZE, colours: str = "lit", linear: bool = False
) -> tuple[trimesh.Scene, dict]:
    """A scene whose vertex-coloured meshes are one mesh with one baked ``size`` x ``size`` texture (``size``
    0: none baked), and what was done (``BakeReport.to_dict`` plus ``colours`` and the meshes of each kind).

    ``colours`` (``COLOURS``): ``lit`` colours are photographs (a scan), compensated for the renderer's lighting
    as ``benchmark scenes fuse`` does; ``base`` colours are baked as they are. Meshes with a UV texture keep it;
    meshes with neither keep their material's colour. ``linear``: the colours are linear (glTF ``COLOR_0``), not
    sRGB (a PLY's, an OBJ's), and are encoded as the sRGB texture holds them."""
    if colours not in COLOURS:
        raise SceneError(f"--colours {colours!r}: choose {' or '.join(COLOURS)}")
    meshes = scene_meshes(scene)
    coloured = [m for m in meshes if has_vertex_colours(m)]
    counts = {
        "vertex_coloured": len(coloured),
        "uv_textured": sum(has_uv_texture(m) for m in meshes),
        "untextured": sum(not has_uv_texture(m) and not has_vertex_colours(m) for m in meshes),
    }
    kept = f"{count_label(counts['uv_textured'], 'UV-textured mesh')} kept as they are"
    if not coloured:
        report = BakeReport(False, f"no vertex colours, nothing baked; {kept}")
        return scene, report.to_dict() | {"meshes": counts}
    if size <= 0:
        message = f"texture baking off (--texture-size 0): {count_label(len(coloured), 'vertex-coloured mesh')} grey"
        return scene, BakeReport(False, message).to_dict() | {"meshes": counts}
    joined = trimesh.util.concatenate([plain_coloured(m, linear) for m in coloured])
    from .scan import lit_colours_table

    baked, report = bake_vertex_colours(joined, size, lit_colours_table() if colours == "lit" else None)
    rest = [m for m in meshes if not has_vertex_colours(m)]
    message = f"{count_label(len(coloured), 'vertex-coloured mesh')}: {report.message}; {kept}"
    space = "linear" if linear else "sRGB"
    done = report.to_dict() | {"message": message, "colours": colours, "colour_space": space, "meshes": counts}
    return trimesh.Scene([*rest, baked]), done


def plain_coloured(mesh: trimesh.Trimesh, linear: bool = False) -> trimesh.Trimesh:
    """The mesh with its vertex colours (sRGB-encoded if ``linear``) as trimesh ``ColorVisuals``."""
    found = vertex_colours(mesh)
    rgb = linear_to_srgb(found[:, :3]) if linear else found[:, :3]
    return trimesh.Trimesh(mesh.vertices, mesh.faces, vertex_colors=rgb, process=False)
