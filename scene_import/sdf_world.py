"""Gazebo worlds: an SDF ``.world``/``.sdf`` file, its models and includes, as one scene bundle.

Every ``<model>`` and ``<include>`` (``model://NAME`` along ``--models`` and ``$GAZEBO_MODEL_PATH``) is composed
with its ``<pose>``, nested models' poses, ``<link>`` and ``<visual>`` poses, into one z-up metric trimesh scene.
Visual geometry: mesh (COLLADA, OBJ, STL, glTF, PLY, with ``<scale>``; their own textures kept), box, cylinder,
sphere, capsule, ellipsoid and plane. Horizontal planes are ground: they become a floor cut to the models'
footprint (plus a margin); a world without one gets such a floor at z = 0. Lights, actors and collisions are not
drawn. A missing model, mesh file or unsupported geometry is a SceneError naming the file and line.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from astarnav_core.paths import existing_file

from .bundle import SceneBundle, sha256_file, write_bundle
from .errors import SceneError
from .navmap import NavMapConfig
from .patterns import textured_boxes, textured_material
from .procedural import material
from .sdf_files import MAX_DEPTH, ModelPath, SdfDoc, child_floats, model_sdf_file, parse_sdf, relative_frame

WORLD_FORMATS = (".sdf", ".world")
FLOOR_MARGIN_M = 1.0
DEFAULT_COLOUR = [0.7, 0.7, 0.7, 1.0]  # Gazebo's untextured grey
BUILT_IN = {"sun": "a light", "ground_plane": "a plane"}  # Gazebo's own models, used when not on the path
GAZEBO_COLOURS = {  # Gazebo/NAME material scripts, as their ambient/diffuse colours
    "White": [1.0, 1.0, 1.0],
    "Grey": [0.7, 0.7, 0.7],
    "DarkGrey": [0.35, 0.35, 0.35],
    "Black": [0.1, 0.1, 0.1],
    "Red": [0.9, 0.1, 0.1],
    "Green": [0.1, 0.8, 0.1],
    "Blue": [0.1, 0.1, 0.9],
    "Yellow": [0.9, 0.9, 0.1],
    "Orange": [1.0, 0.5, 0.1],
    "Wood": [0.6, 0.42, 0.25],
    "WoodFloor": [0.6, 0.42, 0.25],
    "Bricks": [0.6, 0.3, 0.2],
}


@dataclass
class Ground:
    """A horizontal plane: height and xy extent (lo, hi) in the world frame."""

    z: float
    lo: np.ndarray | None  # None: unbounded (Gazebo's ground_plane model)
    hi: np.ndarray | None


@dataclass
class WorldParts:
    """What composing a world collects: placed geometry, ground planes and the model folders used."""

    geometry: list[tuple[str, trimesh.Trimesh | trimesh.Scene, np.ndarray]] = field(default_factory=list)
    grounds: list[Ground] = field(default_factory=list)
    models: dict[str, str] = field(default_factory=dict)  # uri -> folder


class WorldComposer:
    """Walks an SDF world's model tree and collects its visuals in the world frame."""

    def __init__(self, model_path: ModelPath) -> None:
        self.model_path = model_path
        self.parts = WorldParts()
        self.meshes: dict[Path, trimesh.Scene] = {}  # each mesh file read once, however often it is placed

    def add_world(self, doc: SdfDoc) -> None:
        world = doc.root.find("world") if doc.root.tag == "sdf" else None
        if world is None:
            raise SceneError(f"{doc.path}: no <sdf><world> element: not a Gazebo world file")
        self.add_children(doc, world, np.eye(4), "", 0)

    def add_children(self, doc: SdfDoc, el: ET.Element, frame: np.ndarray, prefix: str, depth: int) -> None:
        """The models and includes directly under ``el`` (a world or a model whose frame is ``frame``)."""
        if depth > MAX_DEPTH:
            raise doc.error(el, f"models nested over {MAX_DEPTH} deep: an <include> cycle?")
        for child in el:
            if child.tag == "model":
                self.add_model(doc, child, relative_frame(doc, child, frame, frame), prefix, depth)
            elif child.tag == "include":
                self.add_include(doc, child, frame, prefix, depth)

    def add_model(self, doc: SdfDoc, model: ET.Element, frame: np.ndarray, prefix: str, depth: int) -> None:
        """A model at ``frame`` (its pose already applied): its links, nested models and includes."""
        name = f"{prefix}{model.get('name', 'model')}"
        for link in model.findall("link"):
            link_frame = relative_frame(doc, link, frame, frame)
            for visual in link.findall("visual"):
                where = f"{name}::{link.get('name', 'link')}::{visual.get('name', 'visual')}"
                self.add_visual(doc, visual, relative_frame(doc, visual, link_frame, frame), where)
        self.add_children(doc, model, frame, f"{name}::", depth + 1)

    def add_include(self, doc: SdfDoc, inc: ET.Element, frame: np.ndarray, prefix: str, depth: int) -> None:
        """An ``<include>``: its model file, placed by the include's pose (or the model's own, without one)."""
        uri_el = inc.find("uri")
        if uri_el is None or not (uri_el.text or "").strip():
            raise doc.error(inc, "<include> without a <uri>")
        uri = uri_el.text.strip()
        builtin = uri.removeprefix("model://")
        if uri.startswith("model://") and builtin in BUILT_IN and self.model_path.find(builtin) is None:
            if builtin == "ground_plane":
                self.parts.grounds.append(Ground(float(relative_frame(doc, inc, frame, frame)[2, 3]), None, None))
            self.parts.models[uri] = f"built in ({BUILT_IN[builtin]})"
            return
        folder = self.model_path.resolve_uri(doc, uri_el, uri)
        if not (folder / "model.config").is_file():
            raise doc.error(uri_el, f"{uri}: {folder} is not a model folder (it has no model.config)")
        self.parts.models[uri] = str(folder)
        model_doc = parse_sdf(model_sdf_file(folder))
        model = model_doc.root.find("model")
        if model is None:
            raise SceneError(f"{model_doc.path}: no <model> element")
        if inc.find("pose") is not None:  # the include's pose replaces the model's own
            placed = relative_frame(doc, inc, frame, frame)
        else:
            placed = relative_frame(model_doc, model, frame, frame)
        model.set("name", (inc.findtext("name") or "").strip() or model.get("name", "model"))
        self.add_model(model_doc, model, placed, prefix, depth + 1)

    def add_visual(self, doc: SdfDoc, visual: ET.Element, frame: np.ndarray, name: str) -> None:
        geom_el = visual.find("geometry")
        if geom_el is None or len(geom_el) == 0:
            raise doc.error(visual, f"visual {name} has no <geometry>")
        shape = geom_el[0]
        if shape.tag == "empty":
            return
        colour = visual_colour(doc, visual.find("material"))
        if shape.tag == "plane":
            self.add_plane(doc, shape, frame, colour, name)
            return
        geometry = self.shape_geometry(doc, shape, colour)
        self.parts.geometry.append((name, geometry, frame))

    def add_plane(self, doc: SdfDoc, shape: ET.Element, frame: np.ndarray, colour, name: str) -> None:
        """A plane facing up is ground; any other is drawn as a 1 cm slab of its size."""
        normal = child_floats(doc, shape, "normal", 3, [0, 0, 1], "normal x y z")
        size = child_floats(doc, shape, "size", 2, [100, 100], "width length")
        up = frame[:3, :3] @ (normal / (np.linalg.norm(normal) or 1.0))
        align = trimesh.geometry.align_vectors([0, 0, 1], normal)
        corners = np.array([[sx, sy, 0, 1] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5)]) * [*size, 1, 1]
        world = (frame @ align @ corners.T).T[:, :3]
        if up[2] > 0.999:
            self.parts.grounds.append(Ground(float(world[:, 2].mean()), world[:, :2].min(0), world[:, :2].max(0)))
            return
        slab = trimesh.creation.box(extents=[*size, 0.01])
        slab.visual = trimesh.visual.TextureVisuals(
            uv=np.zeros((len(slab.vertices), 2)), material=material(colour or DEFAULT_COLOUR)
        )
        self.parts.geometry.append((name, slab, frame @ align))

    def shape_geometry(self, doc: SdfDoc, shape: ET.Element, colour) -> trimesh.Trimesh | trimesh.Scene:
        """The geometry of one ``<geometry>`` child in the visual's frame."""
        if shape.tag == "mesh":
            return self.mesh_geometry(doc, shape, colour)
        if shape.tag == "box":
            mesh = trimesh.creation.box(extents=child_floats(doc, shape, "size", 3, [1, 1, 1], "x y z"))
        elif shape.tag in ("cylinder", "capsule"):
            radius = child_floats(doc, shape, "radius", 1, [0.5], "meters")[0]
            length = child_floats(doc, shape, "length", 1, [1.0], "meters")[0]
            make = trimesh.creation.cylinder if shape.tag == "cylinder" else trimesh.creation.capsule
            mesh = make(radius=radius, height=length)
        elif shape.tag == "sphere":
            mesh = trimesh.creation.icosphere(3, radius=child_floats(doc, shape, "radius", 1, [0.5], "meters")[0])
        elif shape.tag == "ellipsoid":
            mesh = trimesh.creation.icosphere(3)
            mesh.apply_scale(child_floats(doc, shape, "radii", 3, [1, 1, 1], "x y z"))
        else:
            raise doc.error(shape, f"<{shape.tag}> geometry is not supported (mesh, box, cylinder, sphere, plane are)")
        mesh.visual = trimesh.visual.TextureVisuals(
            uv=np.zeros((len(mesh.vertices), 2)), material=material(colour or DEFAULT_COLOUR)
        )
        return mesh

    def mesh_geometry(self, doc: SdfDoc, shape: ET.Element, colour) -> trimesh.Scene:
        """A ``<mesh>``'s file, scaled by ``<scale>`` (and a COLLADA file's unit), with its own textures."""
        uri_el = shape.find("uri")
        if uri_el is None or not (uri_el.text or "").strip():
            raise doc.error(shape, "<mesh> without a <uri>")
        path = self.model_path.resolve_uri(doc, uri_el, uri_el.text)
        if not path.is_file():
            raise doc.error(uri_el, f"mesh file {path} not found (uri {uri_el.text.strip()})")
        if shape.find("submesh") is not None:
            raise doc.error(shape.find("submesh"), "<submesh> is not supported: export that part as its own mesh")
        if path.suffix.lower() == ".dae":
            require_collada(doc, uri_el)
        if path not in self.meshes:
            try:
                self.meshes[path] = trimesh.load(path, force="scene")
            except Exception as exc:
                raise doc.error(uri_el, f"cannot read mesh {path} ({type(exc).__name__}: {exc})") from exc
        scene = self.meshes[path].copy()
        if not scene.geometry:
            raise doc.error(uri_el, f"mesh {path} is empty")
        scale = child_floats(doc, shape, "scale", 3, [1, 1, 1], "x y z") * collada_meter(path)
        for geom in scene.geometry.values():
            if not has_texture(geom):  # SAPIEN draws material colours, not vertex colours
                rgba = colour or plain_colour(geom)
                geom.visual = trimesh.visual.TextureVisuals(
                    uv=np.zeros((len(geom.vertices), 2)), material=material(rgba)
                )
        scene.apply_transform(np.diag([*scale, 1.0]))
        return scene


def visual_colour(doc: SdfDoc, mat: ET.Element | None) -> list[float] | None:
    """RGBA of a visual's ``<material>``: its diffuse (else ambient) colour, or a ``Gazebo/NAME`` script's."""
    if mat is None:
        return None
    for tag in ("diffuse", "ambient"):
        if mat.find(tag) is not None:
            rgba = child_floats(doc, mat, tag, (3, 4), [1, 1, 1, 1], "r g b [a]")
            return [*np.clip(rgba, 0.0, 1.0).tolist(), 1.0][:4]
    script = mat.findtext("script/name", "").strip()
    if script.startswith("Gazebo/") and script[7:] in GAZEBO_COLOURS:
        return [*GAZEBO_COLOURS[script[7:]], 1.0]
    return None


def has_texture(geom) -> bool:
    """Whether a loaded mesh carries an image texture (kept as it is)."""
    visual = getattr(geom, "visual", None)
    mat = getattr(visual, "material", None)
    return any(getattr(mat, a, None) is not None for a in ("image", "baseColorTexture"))


def plain_colour(geom) -> list[float]:
    """RGBA (0-1) of an untextured mesh: its material's colour, or its main vertex/face colour."""
    visual = geom.visual
    source = getattr(visual, "material", None) or visual
    return (np.asarray(source.main_color, float)[:4] / 255.0).tolist()


def collada_meter(path: Path) -> float:
    """The meters per unit a COLLADA file's ``<asset><unit meter=...>`` declares (Gazebo scales by it; trimesh
    does not)."""
    if path.suffix.lower() != ".dae":
        return 1.0
    unit = parse_sdf(path).root.find("asset/unit")
    try:
        meter = float(unit.get("meter", "1")) if unit is not None else 1.0
    except ValueError:
        meter = 1.0
    return meter if np.isfinite(meter) and meter > 0 else 1.0


def require_collada(doc: SdfDoc, el: ET.Element) -> None:
    try:
        import collada  # noqa: F401
    except ImportError as exc:
        raise doc.error(
            el, "reading COLLADA (.dae) meshes needs pycollada: pip install 'astar-nav-bench[scans]'"
        ) from exc


def compose_world(parts: WorldParts, seed: int = 0) -> tuple[trimesh.Scene, str]:
    """One scene of the collected geometry plus the floor, and how the floor was made."""
    scene = trimesh.Scene()
    for name, geometry, frame in parts.geometry:
        if isinstance(geometry, trimesh.Scene):
            for node in geometry.graph.nodes_geometry:
                local, geom_name = geometry.graph[node]
                scene.add_geometry(
                    geometry.geometry[geom_name].copy(), geom_name=f"{name}::{geom_name}", transform=frame @ local
                )
        else:
            scene.add_geometry(geometry, geom_name=name, transform=frame)
    if len(scene.geometry) == 0:
        raise SceneError("the world has no models with visuals (besides ground planes): nothing to navigate")
    lo, hi = scene.bounds[0, :2] - FLOOR_MARGIN_M, scene.bounds[1, :2] + FLOOR_MARGIN_M
    grounds = parts.grounds or [Ground(0.0, None, None)]
    floor = textured_material(np.random.default_rng(seed), "tiles", [0.72, 0.7, 0.66])
    for k, g in enumerate(grounds):
        g_lo = lo if g.lo is None else np.maximum(lo, g.lo)
        g_hi = hi if g.hi is None else np.minimum(hi, g.hi)
        if np.any(g_hi - g_lo <= 0):
            continue
        slab = textured_boxes([[*g_lo, g.z - 0.05]], [[*g_hi, g.z]], floor, 1.0)
        scene.add_geometry(slab, geom_name=f"ground_{k}")
    how = "the world's ground plane" if parts.grounds else "added at z = 0"
    return scene, f"{how}, cut to the models' footprint plus {FLOOR_MARGIN_M:g} m"


def import_sdf_world(
    path: str | Path,
    name: str,
    model_dirs: list[str | Path] | None = None,
    data_root: str | Path | None = None,
    overwrite: bool = False,
    config: NavMapConfig = NavMapConfig(),
) -> SceneBundle:
    """Import a Gazebo world file as a bundle; the world's sha256 and the model folders used are recorded."""
    p = existing_file(path, "world file")
    if p.suffix.lower() not in WORLD_FORMATS:
        raise SceneError(f"{p}: not a Gazebo world ({', '.join(WORLD_FORMATS)})")
    composer = WorldComposer(ModelPath(model_dirs))
    composer.add_world(parse_sdf(p))
    scene, floor = compose_world(composer.parts)
    source = {"kind": "gazebo-world", "path": str(p), "sha256": sha256_file(p), "models": composer.parts.models}
    try:
        return write_bundle(
            name, scene, source, data_root, config, overwrite, extra={"up": "z", "scale": 1.0, "floor": floor}
        )
    except SceneError as exc:
        raise SceneError(f"{p}: {exc}") from exc
