"""Bundle sources: procedural homes and mesh files (.glb, .gltf, .obj, .ply) with --up and --scale; a mesh's
vertex colours are baked into a texture (``scene_import.texture``), which SAPIEN renders."""

from __future__ import annotations

import json
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import trimesh

from astarnav_core.paths import existing_file, scenes_dir

from .bundle import SceneBundle, sha256_file, write_bundle
from .errors import SceneError
from .navmap import NavMapConfig
from .pins import read_meta
from .procedural import build_home
from .texture import TEXTURE_SIZE, bake_scene_colours, has_vertex_colours, scene_meshes

MESH_FORMATS = (".glb", ".gltf", ".obj", ".ply")
GLTF_FORMATS = (".glb", ".gltf")
Y_UP_TO_Z_UP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)


def build_procedural(
    family: str = "quantico",
    seed: int = 0,
    name: str | None = None,
    data_root: str | Path | None = None,
    overwrite: bool = False,
    config: NavMapConfig = NavMapConfig(),
) -> SceneBundle:
    """Generate a procedural home and write it as a bundle (default name ``<family>-<seed>``)."""
    scene, info = build_home(family, seed)
    return write_bundle(
        name or f"{family}-{seed}",
        scene,
        {"kind": "procedural", "family": family, "seed": seed},
        data_root=data_root,
        config=config,
        overwrite=overwrite,
        extra={"up": "z", "scale": 1.0, "layout": info},
    )


def load_mesh_file(path: str | Path) -> trimesh.Scene:
    """Read a mesh file as a trimesh scene; SceneError naming the file for a bad format or content."""
    p = existing_file(path, "mesh file")
    if p.suffix.lower() not in MESH_FORMATS:
        raise SceneError(f"{p}: unsupported mesh format {p.suffix!r} (supported: {', '.join(MESH_FORMATS)})")
    try:
        scene = trimesh.load(p, force="scene")
    except Exception as exc:
        raise SceneError(f"{p}: cannot read mesh ({type(exc).__name__}: {exc})") from exc
    if len(scene.geometry) == 0 or sum(len(getattr(g, "faces", [])) for g in scene.geometry.values()) == 0:
        raise SceneError(f"{p}: mesh is empty (no triangles)")
    return scene


def missing_textures(path: Path) -> list[str]:
    """Image files a ``.gltf`` names that are not where it says (trimesh would drop those textures silently)."""
    if path.suffix.lower() != ".gltf":
        return []
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return []  # load_mesh_file reports the unreadable file
    images = doc.get("images") if isinstance(doc, dict) else None
    uris = [i["uri"] for i in images or [] if isinstance(i, dict) and isinstance(i.get("uri"), str)]
    return [u for u in uris if not u.startswith("data:") and not (path.parent / unquote(u)).is_file()]


def to_z_up(scene: trimesh.Scene, up: str, scale: float) -> trimesh.Scene:
    """Turn a y-up scene z-up (SAPIEN does not; ``auto``: level it on its floor plane) and scale it to meters."""
    if up not in ("y", "z", "auto"):
        raise SceneError(f"--up must be 'y', 'z' or 'auto', not {up!r}")
    if not np.isfinite(scale) or not (1e-4 <= scale <= 1e4):
        raise SceneError(f"--scale {scale} is absurd (allowed: 1e-4 to 1e4)")
    transform = np.diag([scale, scale, scale, 1.0])
    if up == "y":
        transform = transform @ Y_UP_TO_Z_UP
    scene = scene.copy()
    scene.apply_transform(transform)
    if up == "auto":
        from .level import level_scene

        scene = level_scene(scene)[0]
    return scene


def import_mesh(
    path: str | Path,
    name: str,
    up: str = "z",
    scale: float = 1.0,
    data_root: str | Path | None = None,
    overwrite: bool = False,
    config: NavMapConfig = NavMapConfig(),
    source_kind: str = "mesh",
    allow_missing_textures: bool = False,
    texture_size: int = TEXTURE_SIZE,
    colours: str = "lit",
) -> SceneBundle:
    """Import a mesh file as a bundle; the source file's sha256, up axis and scale are recorded.

    Vertex colours (a PLY's, glTF ``COLOR_0``) are baked into a ``texture_size`` texture (0: not baked; they
    render grey), ``colours`` says how (``texture.bake_scene_colours``); ``source.texture`` says what was done.
    A ``.gltf`` whose texture files are missing is refused (its views would lose their colours), unless
    ``allow_missing_textures``: then it imports untextured and ``source.missing_textures`` names the files.
    """
    if isinstance(texture_size, bool) or not isinstance(texture_size, int) or texture_size < 0:
        raise SceneError(f"--texture-size {texture_size!r}: a whole number of texels per side, >= 0 (0: no bake)")
    p = existing_file(path, "mesh file")
    missing = missing_textures(p)
    if missing and not allow_missing_textures:
        raise SceneError(
            f"{p}: texture file(s) {', '.join(missing)} not found beside it in {p.parent}: copy them there, or "
            "pass --allow-missing-textures to import the mesh without them"
        )
    linear = p.suffix.lower() in GLTF_FORMATS  # glTF's COLOR_0 is linear; PLY and OBJ colours are sRGB
    scene, texture = bake_scene_colours(to_z_up(load_mesh_file(p), up, scale), texture_size, colours, linear)
    source = {"kind": source_kind, "path": str(p), "sha256": sha256_file(p), "texture_size": texture_size}
    source["texture"] = texture
    if missing:
        source["missing_textures"] = missing
    try:
        return write_bundle(
            name,
            scene,
            source,
            data_root=data_root,
            config=config,
            overwrite=overwrite,
            extra={"up": up, "scale": scale},
        )
    except SceneError as exc:
        raise SceneError(f"{p}: {exc}") from exc


def reimport_source(
    path: str | Path, name: str, up: str, scale: float, texture_size: int, data_root: str | Path | None = None
) -> dict | None:
    """What importing ``path`` again as ``name`` would record (the overwrite guard's ``source``), or None when
    it cannot give the same mesh bytes: a texture is baked now or was then (UVAtlas is randomised)."""
    texture = read_meta(scenes_dir(data_root) / name).get("source", {}).get("texture") or {}
    p = existing_file(path, "mesh file")
    if texture.get("baked") or (texture_size > 0 and any(map(has_vertex_colours, scene_meshes(load_mesh_file(p))))):
        return None
    return {"sha256": sha256_file(p), "up": up, "scale": scale}
