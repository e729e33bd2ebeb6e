"""Robot maps: a ROS map_server map (YAML + .pgm/.png image) as a scene bundle.

The YAML's keys are map_server's: ``image`` (relative to the YAML), ``resolution`` (m per pixel), ``origin``
``[x, y, yaw]`` (the pose of the image's lower-left pixel), ``negate``, ``occupied_thresh``, ``free_thresh`` and
``mode`` (``trinary``, ``scale`` or ``raw``), read as ROS 2's nav2_map_server reads them. Occupied cells become
2.5 m walls, free cells get a floor and a ceiling, and unknown cells get nothing: with no floor under them the
navmap builder never counts them as free (the agent keeps its radius away from them as from a wall).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
import yaml
from PIL import Image

from astarnav_core.paths import existing_file

from .bundle import SceneBundle, sha256_file, write_bundle
from .errors import SceneError
from .navmap import NavMapConfig
from .patterns import textured_boxes, textured_material
from .procedural import WALL_HEIGHT, material

MODES = ("trinary", "scale", "raw")
REQUIRED = ("image", "resolution", "origin", "occupied_thresh", "free_thresh")
FLOOR_THICK = 0.05
MAX_PIXELS = 16_000_000  # a 200 x 200 m building at 5 cm


@dataclass(frozen=True)
class MapSpec:
    """A map_server YAML, checked."""

    yaml_path: Path
    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


@dataclass(frozen=True)
class MapCells:
    """The map's cells as booleans (nx, ny), cell (i, j) at column i, ``j`` rows up from the image's bottom."""

    occupied: np.ndarray
    free: np.ndarray

    @property
    def unknown(self) -> np.ndarray:
        return ~(self.occupied | self.free)


def key_lines(text: str) -> dict[str, int]:
    """Line (1-based) of each top-level key of a YAML mapping, for errors that name the line."""
    try:
        node = yaml.compose(text)
    except yaml.YAMLError:
        return {}
    if not isinstance(node, yaml.MappingNode):
        return {}
    return {k.value: k.start_mark.line + 1 for k, _ in node.value if isinstance(k, yaml.ScalarNode)}


def read_map_yaml(path: str | Path) -> MapSpec:
    """Read and check a map_server YAML; SceneError naming the file, line and fix for anything wrong."""
    p = existing_file(path, "map YAML")
    try:
        text = p.read_text()
        doc = yaml.safe_load(text)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise SceneError(f"{p}: not a readable YAML file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(doc, dict):
        raise SceneError(f"{p}: not a map_server map (expected keys {', '.join(REQUIRED)})")
    lines = key_lines(text)

    def bad(key: str, why: str) -> SceneError:
        where = f"{p} line {lines[key]}" if key in lines else str(p)
        return SceneError(f"{where}: {key}: {why}")

    missing = [k for k in REQUIRED if k not in doc]
    if missing:
        raise SceneError(f"{p}: missing key(s) {', '.join(missing)} (a map_server map has {', '.join(REQUIRED)})")
    image = Path(str(doc["image"])).expanduser()
    image = image if image.is_absolute() else p.parent / image
    if not image.is_file():
        raise bad("image", f"image file {image} not found (the path is relative to the YAML's folder)")
    resolution = number(doc["resolution"], lambda: bad("resolution", "must be a number of meters per pixel"))
    if not 1e-3 <= resolution <= 1.0:
        raise bad("resolution", f"{resolution} m per pixel is not a building map's (allowed: 0.001 to 1)")
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise bad("origin", f"must be [x, y, yaw], not {origin!r}")
    origin = tuple(number(v, lambda: bad("origin", f"must be [x, y, yaw] numbers, not {origin!r}")) for v in origin)
    thresholds = [number(doc[k], lambda k=k: bad(k, "must be a number between 0 and 1")) for k in REQUIRED[3:]]
    for key, value in zip(REQUIRED[3:], thresholds, strict=True):
        if not 0.0 <= value <= 1.0:
            raise bad(key, f"{value} is not between 0 and 1")
    if thresholds[1] >= thresholds[0]:
        raise bad("free_thresh", f"{thresholds[1]} must be below occupied_thresh {thresholds[0]}")
    negate = doc.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise bad("negate", f"must be 0 or 1, not {negate!r}")
    mode = str(doc.get("mode", "trinary"))
    if mode not in MODES:
        raise bad("mode", f"{mode!r} is not a map_server mode ({', '.join(MODES)})")
    return MapSpec(p, image.resolve(), resolution, origin, bool(negate), *thresholds, mode)


def number(value, error) -> float:
    """``value`` as a finite float, else the SceneError ``error()`` (YAML booleans are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise error()
    return float(value)


def read_cells(spec: MapSpec) -> MapCells:
    """Occupied and free cells of the map image, classified as map_server classifies its pixels."""
    try:
        with Image.open(spec.image) as img:
            if img.width * img.height > MAX_PIXELS:
                raise SceneError(f"{spec.image}: {img.width} x {img.height} pixels is over {MAX_PIXELS} (crop it)")
            has_alpha = "A" in img.getbands() or "transparency" in img.info
            if img.mode.startswith("I"):  # 16-bit grey: to map_server's 0..255
                grey = np.asarray(img, dtype=np.float64) / 257.0
                pixels = np.repeat(grey[..., None], 3, axis=-1)
            else:
                pixels = np.asarray(img.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64)
    except (OSError, ValueError, Image.DecompressionBombError) as exc:
        raise SceneError(f"{spec.image}: cannot read the map image ({type(exc).__name__}: {exc})") from exc
    shade = pixels[..., :3].mean(axis=-1)  # 0..255, the channels' mean
    if spec.mode == "raw":  # the pixel is the occupancy in percent; anything above 100 is unknown
        known = shade <= 100.0
        p_occ = shade / 100.0
    else:
        p_occ = shade / 255.0 if spec.negate else (255.0 - shade) / 255.0
        known = pixels[..., 3] > 0 if spec.mode == "scale" and has_alpha else np.ones(shade.shape, bool)
    occupied = known & (p_occ > spec.occupied_thresh)
    free = known & (p_occ < spec.free_thresh)
    # image rows run top to bottom; cell j counts rows up from the bottom (map_server's convention)
    return MapCells(occupied=occupied[::-1].T.copy(), free=free[::-1].T.copy())


def rectangles(mask: np.ndarray) -> np.ndarray:
    """Cover the True cells of ``mask`` (nx, ny) with rectangles (K, 4) ``i0, j0, i1, j1`` (ends exclusive):
    runs along i in each column j, merged with the identical runs of the columns after it."""
    rects: list[list[int]] = []
    open_runs: dict[tuple[int, int], int] = {}  # (i0, i1) -> index in rects, for runs reaching column j - 1
    padded = np.zeros((mask.shape[0] + 2, mask.shape[1]), dtype=np.int8)
    padded[1:-1] = mask
    edges = np.diff(padded, axis=0)
    for j in range(mask.shape[1]):
        starts, ends = np.flatnonzero(edges[:, j] == 1), np.flatnonzero(edges[:, j] == -1)
        runs = {(int(a), int(b)) for a, b in zip(starts, ends, strict=True)}
        still_open = {}
        for run in runs:
            if run in open_runs:
                k = open_runs[run]
                rects[k][3] = j + 1
            else:
                k = len(rects)
                rects.append([run[0], j, run[1], j + 1])
            still_open[run] = k
        open_runs = still_open
    return np.array(rects, dtype=np.int64).reshape(-1, 4)


def slabs(rects: np.ndarray, resolution: float, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Box corners (K, 3) of map rectangles (cells) between heights ``z0`` and ``z1``, in the map's frame."""
    lo = np.column_stack([rects[:, :2] * resolution, np.full(len(rects), z0)])
    hi = np.column_stack([rects[:, 2:] * resolution, np.full(len(rects), z1)])
    return lo, hi


def map_scene(cells: MapCells, spec: MapSpec, seed: int = 0) -> trimesh.Scene:
    """Walls on the occupied cells, floor and ceiling over the free ones, textured, placed at the map's origin."""
    rng = np.random.default_rng(seed)
    walls, free = rectangles(cells.occupied), rectangles(cells.free)
    parts = {
        "floor": textured_boxes(
            *slabs(free, spec.resolution, -FLOOR_THICK, 0.0), textured_material(rng, "wood", [0.62, 0.47, 0.32]), 1.2
        ),
        "ceiling": textured_boxes(
            *slabs(free, spec.resolution, WALL_HEIGHT, WALL_HEIGHT + FLOOR_THICK), material([0.93, 0.93, 0.9, 1]), 2.0
        ),
    }
    if len(walls):
        wallpaper = textured_material(rng, "wallpaper", [0.78, 0.74, 0.66])
        parts["walls"] = textured_boxes(*slabs(walls, spec.resolution, 0.0, WALL_HEIGHT), wallpaper, 1.0)
    x, y, yaw = spec.origin
    placement = trimesh.transformations.translation_matrix([x, y, 0.0]) @ trimesh.transformations.rotation_matrix(
        yaw, [0, 0, 1]
    )
    scene = trimesh.Scene()
    for name, mesh in parts.items():
        mesh.apply_transform(placement)
        scene.add_geometry(mesh, geom_name=name)
    return scene


def import_ros_map(
    path: str | Path,
    name: str,
    data_root: str | Path | None = None,
    overwrite: bool = False,
    config: NavMapConfig = NavMapConfig(),
) -> SceneBundle:
    """Import a map_server map as a bundle; the YAML's and the image's sha256 and the cell counts are recorded."""
    spec = read_map_yaml(path)
    cells = read_cells(spec)
    if not cells.free.any():
        raise SceneError(
            f"{spec.image}: no free cells (no pixel is below free_thresh {spec.free_thresh} with negate "
            f"{int(spec.negate)} in mode {spec.mode}): check negate and the thresholds"
        )
    cell_m2 = spec.resolution**2
    source = {
        "kind": "ros-map",
        "path": str(spec.yaml_path),
        "sha256": sha256_file(spec.yaml_path),
        "image": str(spec.image),
        "image_sha256": sha256_file(spec.image),
        "resolution": spec.resolution,
        "origin": list(spec.origin),
        "mode": spec.mode,
        "free_m2": round(float(cells.free.sum()) * cell_m2, 3),
        "occupied_m2": round(float(cells.occupied.sum()) * cell_m2, 3),
        "unknown_m2": round(float(cells.unknown.sum()) * cell_m2, 3),
    }
    try:
        return write_bundle(
            name,
            map_scene(cells, spec),
            source,
            data_root=data_root,
            config=config,
            overwrite=overwrite,
            extra={"up": "z", "scale": 1.0},
        )
    except SceneError as exc:
        raise SceneError(f"{spec.yaml_path}: {exc}") from exc
