"""Gibson-scale homes: families whose floor area, rooms, navigation complexity and SSA match a Gibson space.

``gibson-quantico`` matches Gibson's Quantico (85.1 m^2, 6 rooms, navigation complexity 2.58, SSA 1.65) and
``gibson-pleasant`` its Pleasant (162.0 m^2, 11 rooms, 2.40, 1.55): a hallway, rooms of different sizes with
0.8-0.9 m doorways (``gibson_layout``), furniture of real shapes (``furniture``) and textured wood, tile,
carpet and wallpaper (``patterns``). Deterministic by (family, seed); each seed is another home.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from .bundle import SceneBundle, write_bundle
from .errors import SceneError
from .furniture import SIZES, Part, footprint, piece_parts, place_parts
from .gibson_layout import PlanRoom, plan_home, plan_navmap
from .navmap import NavMapConfig
from .patterns import textured_box, textured_material
from .procedural import DOOR_HEIGHT, WALL_THICK, door_zones, hsv, material, overlaps, wall_pieces
from .stats import navigation_complexity


@dataclass(frozen=True)
class GibsonFamily:
    """A family of homes and the Gibson space whose statistics it matches."""

    name: str
    gibson_space: str
    area_m2: float  # Gibson's floor area
    rooms: int
    navigation_complexity: float
    ssa: float
    ceiling: float = 3.0  # m
    aspect: tuple[float, float] = (1.15, 1.45)
    clutter: int = 1  # small items per room


GIBSON_FAMILIES = {
    "gibson-quantico": GibsonFamily("gibson-quantico", "Quantico", 85.1, 6, 2.58, 1.65),
    "gibson-pleasant": GibsonFamily("gibson-pleasant", "Pleasant", 162.0, 11, 2.40, 1.55, aspect=(1.7, 2.1)),
}

FURNISH = {  # room kind: pieces along the walls, in the order they are tried; then the centre piece
    "living": (["sofa", "shelf", "armchair", "plant"], "coffee_table"),
    "kitchen": (["counter", "counter", "bin"], "dining"),
    "bedroom": (["bed", "wardrobe", "nightstand"], None),
    "office": (["desk", "shelf", "bin"], None),
    "bathroom": (["vanity", "bin"], None),
    "storage": (["shelf", "boxes", "boxes"], None),
    "hallway": (["plant"], None),
}
FLOORS = {"living": "wood", "kitchen": "tiles", "bedroom": "carpet", "office": "wood", "bathroom": "tiles",
          "storage": "tiles", "hallway": "wood"}  # fmt: skip
CLUTTER = ("plant", "bin", "boxes")
PLANS = 3  # plans tried per seed
PLAN_NC_GOALS = 30  # goals of the quick navigation complexity of a plan ...
PLAN_RESOLUTION = 0.05  # ... on a grid this coarse (m)
NC_TOLERANCE = 0.06  # a plan's navigation complexity this close to Gibson's is kept
GAP = 0.02  # m between a piece and the wall's face
WALKWAY = 0.9  # m left free in front of a piece
SPACING = 0.6  # m kept between pieces


def with_chairs(parts: list[Part], w: float, d: float, rng: np.random.Generator, both: bool) -> list[Part]:
    """A table's parts plus chairs pulled up to it (one side, or both), in the table's frame shifted by a chair."""
    cw, cd = SIZES["chair"]
    out = [((x0, y0 + cd + 0.05, z0), (x1, y1 + cd + 0.05, z1), f) for (x0, y0, z0), (x1, y1, z1), f in parts]
    n = max(1, int(w // 0.65))
    xs = [w * (k + 0.5) / n - cw / 2 for k in range(n)]
    chair = piece_parts("chair", cw, cd, rng)
    for x in xs:  # near side: backrest away from the table
        out += [((x + a[0], a[1], a[2]), (x + b[0], b[1], b[2]), f) for a, b, f in chair]
        if both:  # far side: mirrored
            far = 2 * (cd + 0.05) + d
            out += [((x + a[0], far - b[1], a[2]), (x + b[0], far - a[1], b[2]), f) for a, b, f in chair]
    return out


def group(kind: str, rng: np.random.Generator) -> tuple[list[Part], float, float]:
    """Parts and footprint (w, d) of one piece, a desk or dining table with its chairs."""
    if kind == "dining":
        w, d = SIZES["table"]
        parts = with_chairs(piece_parts("table", w, d, rng), w, d, rng, both=True)
        return parts, w, d + 2 * (SIZES["chair"][1] + 0.05)
    w, d = SIZES[kind]
    w, d = w * rng.uniform(0.9, 1.1), d * rng.uniform(0.95, 1.05)
    parts = piece_parts(kind, w, d, rng)
    if kind == "desk":
        far, x = d + 0.5, w / 2 - 0.22  # a chair pulled up to the desk, its backrest away from it
        chair = piece_parts("chair", 0.45, 0.45, rng)
        parts += [((x + a[0], far - b[1], a[2]), (x + b[0], far - a[1], b[2]), f) for a, b, f in chair]
        return parts, w, far
    return parts, w, d


def wall_rect(room, side: str, t: float, ext: tuple[float, float]) -> tuple[float, float, float, float]:
    """Footprint rectangle of a piece of world extent ``ext`` with its back on wall ``side``, ``t`` along it."""
    g = WALL_THICK + GAP
    ex, ey = ext
    if side == "S":
        return (room.x0 + g + t, room.y0 + g, room.x0 + g + t + ex, room.y0 + g + ey)
    if side == "N":
        return (room.x0 + g + t, room.y1 - g - ey, room.x0 + g + t + ex, room.y1 - g)
    if side == "W":
        return (room.x0 + g, room.y0 + g + t, room.x0 + g + ex, room.y0 + g + t + ey)
    return (room.x1 - g - ex, room.y0 + g + t, room.x1 - g, room.y0 + g + t + ey)


def furnish(rng: np.random.Generator, plan_room: PlanRoom, clutter: int) -> list[tuple[str, list[Part]]]:
    """Pieces placed along the room's walls (never in front of a doorway, a walkway kept in front of each),
    a centre piece where it fits, and small clutter."""
    room = plan_room.room
    wall_kinds, centre = FURNISH[plan_room.kind]
    kinds = list(wall_kinds) + [str(k) for k in rng.choice(CLUTTER, size=clutter)]
    blocked = door_zones(room, clear=1.1)
    inner_w, inner_d = room.x1 - room.x0 - 2 * (WALL_THICK + GAP), room.y1 - room.y0 - 2 * (WALL_THICK + GAP)
    placed: list[tuple[str, list[Part]]] = []
    for kind in kinds:
        parts, w, d = group(kind, rng)
        for _ in range(25):
            side = str(rng.choice(["S", "N", "W", "E"]))
            ext = footprint(side, w, d)
            along, across = (inner_w, inner_d) if side in "SN" else (inner_d, inner_w)
            if (ext[0] if side in "SN" else ext[1]) > along or (d + WALKWAY > across):
                continue
            t = float(rng.uniform(0, along - (ext[0] if side in "SN" else ext[1])))
            rect = wall_rect(room, side, t, ext)
            if any(overlaps(rect, b) for b in blocked):
                continue
            placed.append((kind, place_parts(parts, rect[:2], side, w, d)))
            blocked.append((rect[0] - SPACING, rect[1] - SPACING, rect[2] + SPACING, rect[3] + SPACING))
            break
    if centre:
        parts, w, d = group(centre, rng)
        cx, cy = room.centre
        rect = (cx - w / 2, cy - d / 2, cx + w / 2, cy + d / 2)
        margin = (rect[0] - 0.8, rect[1] - 0.8, rect[2] + 0.8, rect[3] + 0.8)
        inside = margin[0] > room.x0 and margin[1] > room.y0 and margin[2] < room.x1 and margin[3] < room.y1
        if inside and not any(overlaps(margin, b) for b in blocked):
            placed.append((centre, place_parts(parts, rect[:2], "S", w, d)))
    return placed


def finishes(rng: np.random.Generator) -> dict:
    """The home's furniture materials by finish."""
    wood = hsv(rng.uniform(0.05, 0.1), rng.uniform(0.4, 0.65), rng.uniform(0.45, 0.75))
    return {
        "wood": textured_material(rng, "wood", wood[:3]),
        "fabric": textured_material(rng, "fabric", hsv(rng.uniform(0, 1), rng.uniform(0.2, 0.5), 0.6)[:3]),
        "light": material(hsv(rng.uniform(0, 1), 0.1, 0.9)),
        "dark": material(hsv(rng.uniform(0, 1), 0.3, 0.25)),
        "metal": material([0.62, 0.63, 0.66, 1.0]),
        "plant": material(hsv(rng.uniform(0.25, 0.38), 0.6, 0.45)),
    }


def room_meshes(rng: np.random.Generator, plan_room: PlanRoom, pieces, fam: GibsonFamily, floors: dict, mats: dict):
    """Floor, walls (wallpaper), ceiling and furniture meshes of one room."""
    room = plan_room.room
    base = np.array(hsv(rng.uniform(0, 1), rng.uniform(0.1, 0.35), rng.uniform(0.7, 0.92))[:3])
    wall = textured_material(rng, "wallpaper", base)
    meshes = [textured_box((room.x0, room.y0, -0.05), (room.x1, room.y1, 0.0), floors[FLOORS[plan_room.kind]], 1.2)]
    for side in "WESN":
        meshes += [textured_box(lo, hi, wall, 1.0) for lo, hi in wall_pieces(room, side, fam.ceiling)]
    ceiling = (room.x0, room.y0, fam.ceiling), (room.x1, room.y1, fam.ceiling + 0.05)
    meshes.append(textured_box(*ceiling, mats["ceiling"], 2.0))
    for _kind, parts in pieces:
        meshes += [textured_box(lo, hi, mats[finish], 0.6) for lo, hi, finish in parts]
    return meshes


def band_footprints(furnished: list[list[tuple[str, list[Part]]]]) -> list[tuple[float, float, float, float]]:
    """Footprints (x0, y0, x1, y1) of the furniture parts within the agent's height band (navmap obstacles)."""
    cfg = NavMapConfig()
    return [
        (lo[0], lo[1], hi[0], hi[1])
        for pieces in furnished
        for _kind, parts in pieces
        for lo, hi, _f in parts
        if hi[2] > cfg.max_climb and lo[2] < cfg.agent_height
    ]


def furnished_plan(fam: GibsonFamily, seed: int, rooms: int):
    """(rng, plan, furniture per room, plan NC): a plan whose rooms each have one doorway, then further
    doorways tried in random order, each kept unless it takes the navigation complexity (measured quickly on
    the plan's drawn navmap with its furniture) below Gibson's band, until it falls within it; up to ``PLANS``
    plans, the closest of all the homes tried kept."""
    rng = np.random.default_rng([sum(map(ord, fam.name)), int(seed), 25])
    lo, hi = fam.navigation_complexity * (1 - NC_TOLERANCE), fam.navigation_complexity * (1 + NC_TOLERANCE)

    def furnished_nc(candidate):
        furniture_rng = np.random.default_rng([sum(map(ord, fam.name)), int(seed), 26, len(candidate.doors)])
        furnished = [furnish(furniture_rng, r, fam.clutter) for r in candidate.rooms]
        nav = plan_navmap(candidate, band_footprints(furnished), res=PLAN_RESOLUTION)
        return furnished, navigation_complexity(nav, goals=PLAN_NC_GOALS)

    best = None

    def keep_closest(candidate, furnished, nc) -> None:
        nonlocal best
        if best is None or abs(nc - fam.navigation_complexity) < abs(best[2] - fam.navigation_complexity):
            best = (candidate, furnished, nc)

    for _ in range(PLANS):
        plan = plan_home(rng, fam.area_m2 * rng.uniform(0.97, 1.03), rooms, fam.aspect)
        furnished, nc = furnished_nc(plan)
        keep_closest(plan, furnished, nc)
        for k in rng.permutation(len(plan.connections)):
            if nc <= hi:
                break
            trial = plan.with_door(rng, *plan.connections[int(k)])
            trial_furnished, trial_nc = furnished_nc(trial)
            keep_closest(trial, trial_furnished, trial_nc)
            if trial_nc >= lo:
                plan, furnished, nc = trial, trial_furnished, trial_nc
        if lo <= best[2] <= hi:
            break
    plan, furnished, nc = best
    return rng, plan, furnished, nc


def build_gibson_home(family: str, seed: int, rooms: int | None = None) -> tuple[trimesh.Scene, dict]:
    """A Gibson-scale home as a z-up trimesh scene (meters) and its layout (rooms with bounds and kinds)."""
    if family not in GIBSON_FAMILIES:
        raise SceneError(f"unknown Gibson-scale family {family!r}; known: {', '.join(GIBSON_FAMILIES)}")
    fam = GIBSON_FAMILIES[family]
    rng, plan, furnished, nc = furnished_plan(fam, seed, rooms or fam.rooms)
    mats = finishes(rng) | {"ceiling": material([0.93, 0.93, 0.9, 1.0])}
    floors = {
        "wood": textured_material(rng, "wood", hsv(rng.uniform(0.06, 0.1), 0.5, rng.uniform(0.5, 0.75))[:3]),
        "tiles": textured_material(rng, "tiles", hsv(rng.uniform(0, 1), 0.08, rng.uniform(0.75, 0.9))[:3]),
        "carpet": textured_material(rng, "carpet", hsv(rng.uniform(0, 1), 0.3, rng.uniform(0.45, 0.7))[:3]),
    }
    scene = trimesh.Scene()
    info = {"family": family, "seed": int(seed), "gibson_space": fam.gibson_space, "size": [plan.width, plan.depth]}
    info |= {"ceiling": fam.ceiling, "door_height": DOOR_HEIGHT, "rooms": [], "doors": [list(d) for d in plan.doors]}
    info["plan_navigation_complexity"] = round(nc, 3)
    for k, (plan_room, pieces) in enumerate(zip(plan.rooms, furnished, strict=True)):
        meshes = room_meshes(rng, plan_room, pieces, fam, floors, mats)
        for i, mesh in enumerate(meshes):
            scene.add_geometry(mesh, geom_name=f"room{k}_{plan_room.kind}_{i}")
        r = plan_room.room
        info["rooms"].append({"bounds": [r.x0, r.y0, r.x1, r.y1], "kind": plan_room.kind})
        info["rooms"][-1]["furniture"] = [kind for kind, _ in pieces]
    return scene, info


def build_gibson_bundle(
    family: str,
    seed: int,
    name: str | None = None,
    data_root: str | Path | None = None,
    overwrite: bool = False,
    rooms: int | None = None,
) -> SceneBundle:
    """Build a Gibson-scale home and write it as a bundle (default name ``<family>-<seed>``)."""
    scene, info = build_gibson_home(family, seed, rooms)
    return write_bundle(
        name or f"{family}-{seed}",
        scene,
        {"kind": "procedural", "family": family, "seed": int(seed)},
        data_root=data_root,
        overwrite=overwrite,
        extra={"up": "z", "scale": 1.0, "layout": info},
    )
