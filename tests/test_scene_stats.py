"""Scene statistics on meshes whose answers are known by hand: a box room with a pillar, two rooms and a door."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from benchmark.cli import main
from scene_import import SceneBundle, import_mesh
from scene_import.stats import distance_summary, scene_stats
from tests.scene_fixtures import box_room_with_pillar, two_rooms

DOOR = 0.9


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("stats")
    for name, scene in [("box", box_room_with_pillar()), ("two", two_rooms(DOOR))]:
        path = root / f"{name}.glb"
        scene.export(path)
        import_mesh(path, name, data_root=root)
    return root


@pytest.fixture(scope="module")
def box(root) -> dict:
    return scene_stats(SceneBundle.load("box", root))


@pytest.fixture(scope="module")
def two(root) -> dict:
    return scene_stats(SceneBundle.load("two", root))


def test_box_room_gibson_metrics(box):
    g = box["gibson"]
    # the floor slab spans the outer walls: 4.2 x 3.2 m
    assert g["floor_area_m2"] == pytest.approx(4.2 * 3.2, abs=1e-3)
    assert (g["rooms"], g["rooms_from"]) == (1, "navmap segmentation")
    # inner faces: floor and ceiling less the pillar, four walls and the pillar's sides, 2.5 m high
    inner = 2 * (4 * 3 - 0.25) + (2 * (4 + 3)) * 2.5 + 4 * 0.5 * 2.5
    assert g["inner_surface_m2"] == pytest.approx(inner, rel=0.02)
    assert g["hull_volume_m3"] == pytest.approx(4.2 * 3.2 * 2.6, rel=1e-3)
    assert g["ssa"] == pytest.approx(inner / (4.2 * 3.2 * 2.6), rel=0.02)
    # the only detour is around the pillar: a few percent at most
    assert 1.0 < g["navigation_complexity"] < 1.1


def test_box_room_navmap_figures(box):
    n = box["navmap"]
    assert n["islands"] == 1
    # free: the room less 0.1 m along the walls, less the pillar grown by 0.1 m (rounded corners)
    free = 3.8 * 2.8 - (0.7 * 0.7 - (4 - np.pi) * 0.1**2)
    assert n["free_area_m2"] == pytest.approx(free, abs=0.15)
    assert n["narrowest_passage_m"] == pytest.approx(1.25, abs=0.06)  # beside the pillar
    assert n["clutter"] == pytest.approx(0.25 / 12, abs=0.01)  # the pillar over the room


def test_two_rooms_and_a_door(two):
    g, n = two["gibson"], two["navmap"]
    assert g["floor_area_m2"] == pytest.approx(6 * 3, abs=1e-3)
    assert (g["rooms"], g["rooms_from"]) == (2, "navmap segmentation")
    # inner wall length: room A 3 x 2.8 + 1.9 beside the door + 0.2 of jambs; room B 2 x 2.9 + 2.8 + 1.9
    walls = (3 * 2.8 + 1.9 + 0.2 + 2 * 2.9 + 2.8 + 1.9) * 2.5
    floors = 2.8 * 2.8 + 2.9 * 2.8 + 0.1 * DOOR  # with the doorway's threshold
    assert g["inner_surface_m2"] == pytest.approx(walls + 2 * floors, rel=0.02)
    assert g["ssa"] == pytest.approx((walls + 2 * floors) / (6 * 3 * 2.6), rel=0.02)
    # pairs in different rooms go through the door: (1.5, 2.8) -> (4.5, 2.8) is 3 m straight, ~3.5 m walked
    assert 1.15 < g["navigation_complexity"] < 2.0
    assert n["narrowest_passage_m"] == pytest.approx(DOOR, abs=0.06)
    assert n["islands"] == 1


def test_distance_summary_by_hand():
    s = distance_summary(np.array([2.0, 4.0, 3.0]), np.array([1.0, 4.0, 2.0]))
    assert s["episodes"] == 3
    assert s["geodesic_m"]["mean"] == pytest.approx(3.0)
    assert s["ratio"]["median"] == pytest.approx(1.5)


def test_cli_stats_with_episodes_and_json(root, tmp_path, capsys):
    from tasks.episodes import make_episodes, save_episodes

    bundle = SceneBundle.load("two", root)
    episodes = save_episodes(tmp_path / "ep.json", make_episodes(bundle, "test", 12))
    out = tmp_path / "stats.json"
    rc = main(["scenes", "stats", "two", "--data-root", str(root), "--episodes", str(episodes), "--json", str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["episodes"]["episodes"] == 12
    assert doc["episodes"]["ratio"]["p10"] >= 1.0
    assert doc["gibson"]["rooms"] == 2
    assert "navigation complexity" in capsys.readouterr().out


def test_cli_stats_missing_or_broken_bundle(root, tmp_path, capsys):
    assert main(["scenes", "stats", "nowhere", "--data-root", str(root)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: unknown scene 'nowhere'") and "\n" not in err and "build it" not in err
    assert main(["scenes", "stats", "gibson-pleasant-4", "--data-root", str(root)]) == 2  # a family's home, not built
    err = capsys.readouterr().err.strip()
    assert err.endswith("build it with `benchmark scenes build --family gibson-pleasant --seed 4`") and "\n" not in err
    broken = tmp_path / "scenes" / "broken"
    broken.mkdir(parents=True)
    for f in ("scene.json", "mesh.glb", "navmap.npz"):
        (broken / f).write_text("{not json")
    assert main(["scenes", "stats", "broken", "--data-root", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "scene.json: corrupt" in err and "\n" not in err
