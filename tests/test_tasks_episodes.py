"""tasks.episodes: sampling rules, Habitat pointnav_v1 round trip, bad files, ``benchmark episodes make``."""

import gzip
import json
import math

import numpy as np
import pytest

from benchmark.cli import main as cli_main
from scene_import import AstarNavError, SceneBundle, build_procedural, geodesic_distance
from tasks.episodes import (
    Episode,
    default_episodes_path,
    geodesic_range,
    load_episodes,
    make_episodes,
    save_episodes,
)
from tasks.errors import TaskError


@pytest.fixture(scope="module")
def homes(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    return root, build_procedural("quantico", 0, data_root=root), build_procedural("pleasant", 0,
                                                                                    data_root=root)


def test_sampling_rules_and_determinism(homes):
    _, home, _ = homes
    eps = make_episodes(home, "train", 30, seed=3)
    again = make_episodes(home, "train", 30, seed=3)
    assert [e.to_habitat() for e in eps] == [e.to_habitat() for e in again]
    lo, hi = geodesic_range(home)
    assert lo == 1.0 and 5.0 < hi <= 30.0
    nav = home.navmap
    ratios = []
    for e in eps:
        assert nav.island_at(e.start_xy) == nav.island_at(e.goal_xy) == nav.largest_island
        assert lo <= e.geodesic_distance <= hi
        assert geodesic_distance(nav, e.start_xy, e.goal_xy) == pytest.approx(e.geodesic_distance)
        assert -math.pi <= e.start_yaw < math.pi
        ratios.append(e.geodesic_distance / np.linalg.norm(e.start_xy - e.goal_xy))
    assert np.mean(np.array(ratios) >= 1.1) > 0.6
    # other splits draw from other random streams: no shared start
    test = make_episodes(home, "test", 30, seed=3)
    train_starts = {tuple(np.round(e.start_xy, 6)) for e in eps}
    assert not train_starts & {tuple(np.round(e.start_xy, 6)) for e in test}


def test_round_trip_ours(homes, tmp_path):
    _, home, _ = homes
    eps = make_episodes(home, "val", 5, seed=0)
    for name in ("v.json", "v.json.gz"):
        back = load_episodes(save_episodes(tmp_path / name, eps), home)
        assert [e.to_habitat() for e in back] == [e.to_habitat() for e in eps]
        for a, b in zip(eps, back, strict=True):
            np.testing.assert_allclose(a.start_xy, b.start_xy)
            assert a.start_yaw == pytest.approx(b.start_yaw)
    assert gzip.decompress((tmp_path / "v.json.gz").read_bytes()).startswith(b'{"episodes"')


def test_habitat_file_imports_with_frame_conversion(homes, tmp_path):
    _, home, _ = homes
    sampled = make_episodes(home, "val", 1, seed=5)[0]
    start, goal = sampled.start_xy, sampled.goal_xy
    theta = 0.7  # Habitat rotation about +y
    record = {  # as in habitat-lab's pointnav_v1 files: y-up positions, [x, y, z, w] quaternion
        "episode_id": "17", "scene_id": "data/scene_datasets/quantico-0.glb",
        "start_position": [start[0], 0.0, -start[1]],
        "start_rotation": [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)],
        "goals": [{"position": [goal[0], 0.0, -goal[1]], "radius": None}],
        "info": {"geodesic_distance": 4.2, "difficulty": "medium"},
        "shortest_paths": None, "start_room": None,
    }
    (tmp_path / "hab.json").write_text(json.dumps({"episodes": [record]}))
    ep = load_episodes(tmp_path / "hab.json", home)[0]
    np.testing.assert_allclose(ep.start_xy, start)
    np.testing.assert_allclose(ep.goal_xy, goal)
    assert ep.start_yaw == pytest.approx(theta + math.pi / 2)  # Habitat looks along -z: our +y at theta = 0
    assert (ep.episode_id, ep.scene, ep.geodesic_distance, ep.radius) == ("17", "quantico-0", 4.2, 0.2)
    assert ep.info["difficulty"] == "medium"
    out = ep.to_habitat()
    np.testing.assert_allclose(out["start_position"], record["start_position"], atol=1e-12)
    np.testing.assert_allclose(out["start_rotation"], record["start_rotation"], atol=1e-12)
    again = load_episodes(save_episodes(tmp_path / "again.json.gz", [ep]), home)[0]
    assert again.to_habitat() == out


def test_bad_files(homes, tmp_path):
    _, home, other = homes
    ok = make_episodes(home, "val", 2, seed=0)
    (tmp_path / "bad.json").write_text('{"episodes": [')
    with pytest.raises(TaskError, match="malformed episodes file"):
        load_episodes(tmp_path / "bad.json")
    (tmp_path / "nokey.json").write_text(json.dumps({"episodes": [{"episode_id": 1}]}))
    with pytest.raises(TaskError, match="malformed episode #0"):
        load_episodes(tmp_path / "nokey.json")
    (tmp_path / "trunc.json.gz").write_bytes(gzip.compress(b'{"episodes": []}')[:12])
    with pytest.raises(TaskError, match="malformed"):
        load_episodes(tmp_path / "trunc.json.gz")
    with pytest.raises(AstarNavError, match="not found"):
        load_episodes(tmp_path / "missing.json")
    path = save_episodes(tmp_path / "q.json.gz", ok)
    with pytest.raises(TaskError, match="is for scene 'quantico-0'.*not 'pleasant-0'"):
        load_episodes(path, other)
    wall = np.argwhere(~home.navmap.free)[0]
    off = Episode("9", home.name, home.navmap.cell_to_world(wall), 0.0, ok[0].goal_xy, 3.0,
                  scene_sha256=home.sha256)
    with pytest.raises(TaskError, match="start .* is off the navigable map"):
        load_episodes(save_episodes(tmp_path / "off.json", [off]), home)
    # a failed write leaves the previous file whole
    before = path.read_bytes()
    broken = Episode("x", home.name, np.array([object(), 0.0]), 0.0, ok[0].goal_xy, 3.0)
    with pytest.raises(TypeError):
        save_episodes(path, [broken])
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_cli_episodes_make(homes, capsys):
    root, home, _ = homes
    assert cli_main(["episodes", "make", "--scene", home.name, "--split", "val", "-n", "4", "--seed", "1",
                     "--data-root", str(root)]) == 0
    printed = capsys.readouterr().out.strip().splitlines()[-1]
    assert printed == str(default_episodes_path(home, "val"))
    eps = load_episodes(printed, SceneBundle.load(home.name, root))
    assert len(eps) == 4 and eps[0].info["split"] == "val"
    assert cli_main(["episodes", "make", "--scene", "nowhere", "--data-root", str(root)]) == 2
    assert "unknown scene 'nowhere'" in capsys.readouterr().err
