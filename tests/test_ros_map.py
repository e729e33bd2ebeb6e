"""ROS map_server maps as scene bundles: a two-room floor plan with a closed closet and unknown cells, known by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from astarnav_core.paths import scenes_dir
from benchmark.cli import main as cli_main
from scene_import import SceneBundle
from scene_import.ros_map import read_cells, read_map_yaml, rectangles
from scene_import.sapien_scene import BundleViewer
from tests.world_fixtures import (
    BUILDING,
    DOOR_AB,
    ROOM_A,
    ROOM_B,
    ROOM_C,
    UNKNOWN_IN_A,
    cell_box_m,
    floor_plan_grid,
    write_floor_plan,
)

R = 0.1  # the navmap's agent radius: free space keeps it from walls and from unknown cells alike


@pytest.fixture(scope="module")
def plan(tmp_path_factory) -> tuple[Path, SceneBundle]:
    """The floor plan imported through the CLI: (data root, bundle)."""
    folder = tmp_path_factory.mktemp("map")
    yaml_path = write_floor_plan(folder)
    root = folder / "data"
    assert cli_main(["scenes", "import", str(yaml_path), "--name", "plan", "--data-root", str(root)]) == 0
    return root, SceneBundle.load("plan", root)


def centre(rect) -> np.ndarray:
    x0, x1, y0, y1 = cell_box_m(rect)
    return np.array([(x0 + x1) / 2, (y0 + y1) / 2])


def inside(rect, d: float = 0.4) -> np.ndarray:
    """A point ``d`` m in from the room's lower-left corner (room A's centre is the unknown patch)."""
    x0, _, y0, _ = cell_box_m(rect)
    return np.array([x0 + d, y0 + d])


def eroded(rect, r: float = R) -> float:
    x0, x1, y0, y1 = cell_box_m(rect)
    return (x1 - x0 - 2 * r) * (y1 - y0 - 2 * r)


def test_map_cells_read_as_map_server_reads_them(plan):
    """The image's rows run top to bottom, the grid's y upwards; the three classes come back cell for cell."""
    root, bundle = plan
    spec = read_map_yaml(bundle.meta["source"]["path"])
    cells = read_cells(spec)
    grid = floor_plan_grid()
    assert np.array_equal(cells.free, grid == 0) and np.array_equal(cells.occupied, grid == 100)
    assert np.array_equal(cells.unknown, grid == -1)
    rects = rectangles(cells.occupied)
    covered = np.zeros_like(cells.occupied)
    for i0, j0, i1, j1 in rects:
        assert not covered[i0:i1, j0:j1].any()  # no overlaps
        covered[i0:i1, j0:j1] = True
    assert np.array_equal(covered, cells.occupied) and len(rects) < cells.occupied.sum() / 20  # runs merged


def test_free_space_islands_walls_and_unknown(plan):
    """Free area as computed by hand (each room shrunk by the agent radius, the unknown patch grown by it, the
    doorway), two islands (A+B joined by the door, closet C alone), walls where the map is occupied, unknown never
    free."""
    _, bundle = plan
    nav = bundle.navmap
    hole = 0.5 * 0.5 + 4 * 0.5 * R + math.pi * R**2
    door = (0.9 - 2 * R) * (0.1 + 2 * R)
    ab = eroded(ROOM_A) - hole + eroded(ROOM_B) + door
    assert nav.islands.max() == 2
    a, b, c = (int(nav.island_at(inside(r))) for r in (ROOM_A, ROOM_B, ROOM_C))
    assert a == b == nav.largest_island and c not in (0, a)
    assert nav.largest_area_m2 == pytest.approx(ab, abs=0.1)
    assert float((nav.islands == c).sum()) * nav.resolution**2 == pytest.approx(eroded(ROOM_C), abs=0.05)

    grid = floor_plan_grid()
    cells = nav.world_to_cell(cell_centres(np.argwhere(grid == 100)))
    assert nav.obstacles[cells[:, 0], cells[:, 1]].mean() > 0.99  # the occupied cells block
    unknown = nav.world_to_cell(cell_centres(np.argwhere(grid == -1)))
    assert not nav.free[unknown[:, 0], unknown[:, 1]].any()  # no unknown cell is navigable
    assert not nav.is_free(centre(UNKNOWN_IN_A))
    x0, x1, y0, y1 = cell_box_m(BUILDING)
    assert not nav.is_free(np.array([[x0 - 0.3, y0 - 0.3], [x1 + 0.3, (y0 + y1) / 2]])).any()
    assert bundle.meta["source"]["free_m2"] == pytest.approx((grid == 0).sum() * 0.05**2)


def cell_centres(ij: np.ndarray) -> np.ndarray:
    x0, _, y0, _ = cell_box_m((0, 0, 0, 0))
    return np.array([x0, y0]) + (ij + 0.5) * 0.05


def test_a_view_shows_the_walls_at_their_distance(plan):
    """SAPIEN renders the extruded walls: from room A the A|B wall and A's west wall are where the map put them, and
    the walls and floor carry textures (the view is not flat)."""
    _, bundle = plan
    viewer = BundleViewer(bundle, 32, 32)
    ax0, ax1, _, _ = cell_box_m(ROOM_A)
    _, _, dy0, dy1 = cell_box_m(DOOR_AB)
    eye = np.array([0.0, dy1 + 0.7])  # in room A, level with no door and no unknown patch
    east = viewer.view(eye, 0.0)
    west = viewer.view(eye, math.pi)
    assert east.depth[15:17, 15:17].mean() == pytest.approx(ax1 - eye[0], abs=0.03)
    assert west.depth[15:17, 15:17].mean() == pytest.approx(eye[0] - ax0, abs=0.03)
    assert east.depth.max() < 5.0  # walls, floor and ceiling all round: no sky
    assert east.rgb.reshape(-1, 3).std(axis=0).max() > 8


def test_bad_maps_are_refused_with_the_file_and_line(tmp_path, capsys):
    """A missing image, bad values and options for meshes only: one line naming the file (and line), exit 2, no
    bundle."""
    root = tmp_path / "data"
    cases = [
        ({"image": "gone.pgm"}, ["gone.pgm", "line 1", "relative to the YAML"]),
        ({"origin": "[0, 0]"}, ["line 3", "origin", "[x, y, yaw]"]),
        ({"free_thresh": 0.9}, ["line 6", "below occupied_thresh"]),
        ({"mode": "fancy"}, ["mode", "trinary"]),
    ]
    for k, (overrides, words) in enumerate(cases):
        yaml_path = write_floor_plan(tmp_path / f"m{k}", **overrides)
        argv = ["scenes", "import", str(yaml_path), "--name", f"bad{k}", "--data-root", str(root)]
        assert cli_main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(yaml_path) in err, err
        for w in words:
            assert w in err, (w, err)
    yaml_path = write_floor_plan(tmp_path / "up")
    assert cli_main(["scenes", "import", str(yaml_path), "--name", "up", "--up", "y", "--data-root", str(root)]) == 2
    assert "--up" in capsys.readouterr().err
    (tmp_path / "m9").mkdir()
    (tmp_path / "m9" / "plan.yaml").write_text("image: plan.pgm\nresolution: 0.05\n")
    argv = ["scenes", "import", str(tmp_path / "m9" / "plan.yaml"), "--name", "m9", "--data-root", str(root)]
    assert cli_main(argv) == 2
    assert "missing key(s) origin, occupied_thresh, free_thresh" in capsys.readouterr().err
    assert not scenes_dir(root).exists() or not any(scenes_dir(root).iterdir())  # nothing half-written


def test_scale_and_raw_modes_and_negate(tmp_path):
    """scale: a transparent pixel is unknown, a grey one between the thresholds is neither free nor a wall; raw:
    the pixel is the occupancy percent; negate flips light and dark."""
    rgba = np.zeros((1, 4, 4), np.uint8)
    rgba[0, :, :3] = [[254] * 3, [0] * 3, [150] * 3, [254] * 3]
    rgba[0, :, 3] = [255, 255, 255, 0]
    Image.fromarray(rgba, "RGBA").save(tmp_path / "s.png")
    Image.fromarray(np.array([[0, 30, 90, 200]], np.uint8)).save(tmp_path / "r.pgm")

    def cells(image: str, mode: str, negate: int = 0):
        y = tmp_path / f"{image}-{mode}-{negate}.yaml"
        y.write_text(
            f"image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: {negate}\noccupied_thresh: 0.65\n"
            f"free_thresh: 0.25\nmode: {mode}\n"
        )
        c = read_cells(read_map_yaml(y))
        return c.free[:, 0].tolist(), c.occupied[:, 0].tolist()

    assert cells("s.png", "scale") == ([True, False, False, False], [False, True, False, False])
    assert cells("s.png", "trinary") == ([True, False, False, True], [False, True, False, False])
    assert cells("s.png", "trinary", negate=1) == ([False, True, False, False], [True, False, False, True])
    assert cells("r.pgm", "raw") == ([True, False, False, False], [False, False, True, False])


@pytest.mark.slow
def test_a_map_bundle_trains_and_ranks(plan, tmp_path):
    """``benchmark run --scene plan --preset smoke`` trains on the map import and is ranked on a benchmark added on
    it by hand (``leaderboard add`` + ``submit``)."""
    root, _ = plan
    data = ["--data-root", str(root)]
    assert cli_main(["run", "--scene", "plan", "--preset", "smoke", "--budget", "512", *data]) == 0
    run_dir = next((root / "runs").glob("*plan*"))
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["train"]["steps"] >= 512
    assert cli_main(["leaderboard", "add", "plan-v1", "--scene", "plan", "--episodes", "3", *data]) == 0
    assert cli_main(["submit", str(run_dir), "--name", "plan-smoke", "--benchmark", "plan-v1", *data]) == 0
    from leaderboard import Store, leaderboard

    with Store.open(root) as store:
        entries = leaderboard(store, "plan-v1")
    assert "plan-smoke" in {e.name for e in entries}
