"""Small robot maps and Gazebo worlds written by tests (and the docs pictures): layouts known by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

MAP_RES = 0.05
MAP_ORIGIN = (-1.0, -2.0)
# cells (i0, i1, j0, j1), ends exclusive, i along x and j along y from the map's lower-left corner
BUILDING = (10, 110, 10, 60)  # occupied, then the rooms are carved out of it
ROOM_A = (12, 58, 12, 58)  # 2.3 x 2.3 m
ROOM_B = (60, 108, 12, 38)  # 2.4 x 1.3 m, a door to A
ROOM_C = (60, 108, 40, 58)  # 2.4 x 0.9 m, closed: its own island
DOOR_AB = (58, 60, 18, 36)  # 0.9 m wide through the 0.1 m wall
UNKNOWN_IN_A = (30, 40, 30, 40)  # a 0.5 x 0.5 m unknown patch inside room A
MAP_SHAPE = (120, 70)  # cells; all outside the building is unknown


def cell_box_m(rect: tuple[int, int, int, int]) -> tuple[float, float, float, float]:
    """World x0, x1, y0, y1 of a cell rectangle of the floor plan."""
    i0, i1, j0, j1 = rect
    x, y = MAP_ORIGIN
    return x + i0 * MAP_RES, x + i1 * MAP_RES, y + j0 * MAP_RES, y + j1 * MAP_RES


def floor_plan_grid() -> np.ndarray:
    """map_server values (nx, ny): -1 unknown, 0 free, 100 occupied."""
    grid = np.full(MAP_SHAPE, -1, np.int8)
    rect = lambda r: (slice(r[0], r[1]), slice(r[2], r[3]))  # noqa: E731
    grid[rect(BUILDING)] = 100
    for room in (ROOM_A, ROOM_B, ROOM_C, DOOR_AB):
        grid[rect(room)] = 0
    grid[rect(UNKNOWN_IN_A)] = -1
    return grid


def write_floor_plan(folder: Path, image_name: str = "plan.pgm", **yaml_overrides) -> Path:
    """The floor plan as map_server's PGM (254 free, 0 occupied, 205 unknown) and YAML; returns the YAML."""
    folder.mkdir(parents=True, exist_ok=True)
    grid = floor_plan_grid()
    pixels = np.where(grid == 0, 254, np.where(grid == 100, 0, 205)).astype(np.uint8)
    Image.fromarray(pixels[:, ::-1].T).save(folder / "plan.pgm")  # image rows run top to bottom
    keys = {
        "image": image_name,
        "resolution": MAP_RES,
        "origin": f"[{MAP_ORIGIN[0]}, {MAP_ORIGIN[1]}, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        **yaml_overrides,
    }
    path = folder / "plan.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in keys.items()))
    return path


# The Gazebo world: model://crate included at (2, 0), yawed 90 deg; a nested post at (0, 2) + (1, 0).
CRATE_AT = (2.0, 0.0)
CRATE_BOX = 0.8  # m, the crate's box visual, centred 0.4 m up
SIGN_OFFSET = (0.0, -1.2)  # the textured OBJ cube, in the crate's frame (before its yaw: at +1.2 m in x)
SIGN_SIDE = 0.6  # the OBJ is a 2 m cube scaled by 0.3
STEP_SIDE = 0.4  # the COLLADA cube: 40 units of 1 cm, at -1.2 m in the crate's x
STEP_RGB = (230, 140, 40, 255)
POST_AT = (1.0, 2.0)
POST_RADIUS = 0.2

MODEL_SDF = """<?xml version="1.0"?>
<sdf version="1.6">
  <model name="crate">
    <static>true</static>
    <link name="body">
      <pose>0 0 0.4 0 0 0</pose>
      <visual name="box">
        <geometry><box><size>0.8 0.8 0.8</size></box></geometry>
        <material><diffuse>0.8 0.2 0.2 1</diffuse></material>
      </visual>
      <visual name="sign">
        <pose>1.2 0 -0.1 0 0 0</pose>
        <geometry><mesh><uri>model://crate/meshes/{mesh}</uri><scale>0.3 0.3 0.3</scale></mesh></geometry>
      </visual>
      <visual name="step">
        <pose>-1.2 0 -0.2 0 0 0</pose>
        <geometry><mesh><uri>model://crate/meshes/step.dae</uri></mesh></geometry>
      </visual>
    </link>
  </model>
</sdf>
"""

WORLD_SDF = """<?xml version="1.0"?>
<sdf version="1.6">
  <world name="lab">
    <include><uri>model://sun</uri></include>
    <light name="lamp" type="point"><pose>0 0 2 0 0 0</pose></light>
    <include>
      <uri>model://{model}</uri>
      <name>crate_1</name>
      <pose>2 0 0 0 0 1.5707963267948966</pose>
    </include>
    <model name="group">
      <pose>0 2 0 0 0 0</pose>
      <model name="post">
        <pose>1 0 0 0 0 0</pose>
        <link name="l">
          <pose>0 0 1 0 0 0</pose>
          <visual name="v">
            <geometry><cylinder><radius>0.2</radius><length>2</length></cylinder></geometry>
            <material><script><name>Gazebo/Blue</name></script></material>
          </visual>
        </link>
      </model>
    </model>
  </world>
</sdf>
"""


def textured_cube_obj(folder: Path) -> None:
    """A 2 m cube (centred, z from -1 to 1) with UVs, an MTL and a green/yellow checker texture."""
    folder.mkdir(parents=True, exist_ok=True)
    checker = (np.indices((64, 64)).sum(axis=0) // 16) % 2
    rgb = np.where(checker[..., None] == 1, [40, 200, 60], [230, 210, 30]).astype(np.uint8)
    Image.fromarray(rgb).save(folder / "checker.png")
    (folder / "sign.mtl").write_text("newmtl checker\nKd 1 1 1\nmap_Kd checker.png\n")
    v = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = ["mtllib sign.mtl", *(f"v {x} {y} {z}" for x, y, z in v), "vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    lines.append("usemtl checker")
    for a, b, c, d in quads:
        lines.append(f"f {a + 1}/1 {b + 1}/2 {c + 1}/3")
        lines.append(f"f {a + 1}/1 {c + 1}/3 {d + 1}/4")
    (folder / "sign.obj").write_text("\n".join(lines) + "\n")


def centimetre_cube_dae(path: Path, side_cm: float) -> None:
    """An orange COLLADA cube ``side_cm`` units across whose ``<unit meter="0.01">`` makes them centimetres."""
    cube = trimesh.creation.box(extents=[side_cm] * 3)
    cube.visual.face_colors = STEP_RGB  # written as the COLLADA material's diffuse colour
    text = trimesh.exchange.dae.export_collada(cube).decode()
    path.write_text(text.replace("<up_axis>", '<unit meter="0.01" name="centimeter"/><up_axis>', 1))


def write_world(folder: Path, model: str = "crate", mesh: str = "sign.obj") -> Path:
    """``folder/models/crate`` (model.config, model.sdf, meshes/) and ``folder/lab.world``; returns the world."""
    crate = folder / "models" / "crate"
    textured_cube_obj(crate / "meshes")
    centimetre_cube_dae(crate / "meshes" / "step.dae", STEP_SIDE * 100)
    (crate / "model.config").write_text(
        '<?xml version="1.0"?>\n<model><name>crate</name><sdf version="1.6">model.sdf</sdf></model>\n'
    )
    (crate / "model.sdf").write_text(MODEL_SDF.format(mesh=mesh))
    world = folder / "lab.world"
    world.write_text(WORLD_SDF.format(model=model))
    return world
