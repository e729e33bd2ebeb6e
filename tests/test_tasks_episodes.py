"""tasks.episodes: sampling rules, Habitat pointnav_v1 round trip, bad files, ``benchmark episodes make``."""

import gzip
import json
import math
import re

import numpy as np
import pytest

from benchmark.cli import main as cli_main
from scene_import import AstarNavError, SceneBundle, build_procedural, geodesic_distance
from tasks.episodes import (
    Episode,
    EpisodeRules,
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
    return root, build_procedural("quantico", 0, data_root=root), build_procedural("pleasant", 0, data_root=root)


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


def with_rules(home: SceneBundle, rules: dict | None) -> SceneBundle:
    """The same home with ``episode_rules`` in its metadata (as a family's scene.json would carry them)."""
    meta = {k: v for k, v in home.meta.items() if k != "episode_rules"}
    if rules is not None:
        meta["episode_rules"] = rules
    return SceneBundle(home.path, meta, home.navmap)


def test_scene_episode_rules_draw_long_winding_episodes_and_the_default_is_habitats(homes):
    _, home, _ = homes
    habitat = EpisodeRules()
    assert (habitat.min_geodesic, habitat.min_ratio, habitat.keep_easy) == (1.0, 1.1, 0.05)
    plain = make_episodes(with_rules(home, None), "test", 12, seed=1)
    spelled = make_episodes(with_rules(home, {"min_ratio": 1.1, "keep_easy": 0.05}), "test", 12, seed=1)
    assert [e.to_habitat() for e in spelled] == [e.to_habitat() for e in plain]  # no rules: Habitat's, same draws
    hard = make_episodes(with_rules(home, {"min_geodesic": 3.0, "min_ratio": 1.3, "keep_easy": 0.0}), "test", 12, 1)
    ratios = [e.geodesic_distance / e.info["euclidean_distance"] for e in hard]
    assert min(e.geodesic_distance for e in hard) >= 3.0 and min(ratios) >= 1.3
    assert np.median(ratios) > np.median([e.geodesic_distance / e.info["euclidean_distance"] for e in plain])


@pytest.mark.parametrize(
    "rules, words",
    [
        ({"min_ratio": 0.5}, "min_ratio must be >= 1"),
        ({"min_geodesic": 9.0, "max_geodesic": 4.0}, "min_geodesic < max_geodesic"),
        ({"min_ration": 1.5}, "unknown keys ['min_ration']"),
    ],
)
def test_bad_episode_rules_are_one_clear_error(homes, rules, words):
    _, home, _ = homes
    with pytest.raises(TaskError, match=re.escape(words)):
        make_episodes(with_rules(home, rules), "test", 2)


def test_rules_no_pair_can_meet_name_the_rules(homes):
    _, home, _ = homes
    with pytest.raises(TaskError, match="relax its episode_rules"):
        make_episodes(with_rules(home, {"min_ratio": 50.0, "keep_easy": 0.0}), "test", 1)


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
        "episode_id": "17",
        "scene_id": "data/scene_datasets/quantico-0.glb",
        "start_position": [start[0], 0.0, -start[1]],
        "start_rotation": [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)],
        "goals": [{"position": [goal[0], 0.0, -goal[1]], "radius": None}],
        "info": {"geodesic_distance": 4.2, "difficulty": "medium"},
        "shortest_paths": None,
        "start_room": None,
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
    off = Episode("9", home.name, home.navmap.cell_to_world(wall), 0.0, ok[0].goal_xy, 3.0, scene_sha256=home.sha256)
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
    assert (
        cli_main(
            [
                "episodes",
                "make",
                "--scene",
                home.name,
                "--split",
                "val",
                "-n",
                "4",
                "--seed",
                "1",
                "--data-root",
                str(root),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out.strip().splitlines()[-1]
    assert printed == str(default_episodes_path(home, "val"))
    eps = load_episodes(printed, SceneBundle.load(home.name, root))
    assert len(eps) == 4 and eps[0].info["split"] == "val"
    assert cli_main(["episodes", "make", "--scene", "nowhere", "--data-root", str(root)]) == 2
    assert "unknown scene 'nowhere'" in capsys.readouterr().err


def habitat_record(episode_id: str, scene_id: str, start, goal, floor: float = 0.0) -> dict:
    """A habitat-lab pointnav_v1 record (y-up positions, [x, y, z, w] rotation) for our z-up xy points."""
    return {
        "episode_id": episode_id,
        "scene_id": scene_id,
        "start_position": [start[0], floor, -start[1]],
        "start_rotation": [0.0, 0.0, 0.0, 1.0],
        "goals": [{"position": [goal[0], floor, -goal[1]], "radius": 0.2}],
        "info": {"geodesic_distance": 3.0},
    }


def test_habitat_points_just_off_the_navmap_snap_and_far_ones_are_refused(tmp_path, capsys):
    """The box room's free space is x 0.1..3.9, y 0.1..2.9 (walls at 0 and 4, agent radius 0.1 m)."""
    from scene_import import import_mesh
    from tasks.episodes import import_episodes
    from tests.scene_fixtures import box_room_with_pillar

    box_room_with_pillar().export(tmp_path / "room.glb")
    room = import_mesh(tmp_path / "room.glb", "room", data_root=tmp_path)
    scene_id = "data/scene_datasets/room/room.glb"
    near = [
        habitat_record("a", scene_id, (0.0, 1.0), (3.5, 2.5)),  # start 0.1 m inside the west wall's clearance
        habitat_record("b", scene_id, (3.5, 0.5), (3.5, 3.0)),  # goal 0.1 m off, by the north wall
        habitat_record("c", scene_id, (1.0, 1.0), (3.0, 1.0)),  # both on the map
    ]
    (tmp_path / "near.json").write_text(json.dumps({"episodes": near}))
    episodes, report = import_episodes(tmp_path / "near.json", room)
    assert set(report.snapped) == {"a", "b"} and 0.1 <= report.farthest < 0.16
    assert "2 of 3 episodes snapped" in report.summary()
    for ep in episodes:
        assert room.navmap.is_free(ep.start_xy) and room.navmap.is_free(ep.goal_xy)
    assert np.linalg.norm(episodes[0].start_xy - [0.0, 1.0]) < 0.16
    assert episodes[0].geodesic_distance == pytest.approx(
        geodesic_distance(room.navmap, episodes[0].start_xy, episodes[0].goal_xy)
    )
    assert episodes[2].start_xy.tolist() == [1.0, 1.0] and "snapped_m" not in episodes[2].info
    # the CLI says how many snapped and writes our file, which loads again without snapping
    root = str(tmp_path)
    out = tmp_path / "ours.json.gz"
    args = ["episodes", "import", str(tmp_path / "near.json"), "--scene", "room", "--out", str(out)]
    assert cli_main([*args, "--data-root", root]) == 0
    assert "2 of 3 episodes snapped" in capsys.readouterr().out
    assert len(import_episodes(out, room)[1].snapped) == 0
    # 1 m off: refused, naming the episode; a wider tolerance (the flag) lets it in
    far = [*near, habitat_record("far-7", scene_id, (-0.9, 1.0), (3.0, 1.0))]
    (tmp_path / "far.json").write_text(json.dumps({"episodes": far}))
    with pytest.raises(TaskError, match=r"episode far-7: start \[-0.9, 1.0\] is off the navigable map .* by 1.0"):
        import_episodes(tmp_path / "far.json", room)
    assert (
        cli_main(
            [
                "episodes",
                "import",
                str(tmp_path / "far.json"),
                "--scene",
                "room",
                "--out",
                str(tmp_path / "not-written.json"),
                "--data-root",
                root,
            ]
        )
        == 2
    )
    assert "far-7" in capsys.readouterr().err and not (tmp_path / "not-written.json").exists()
    assert len(import_episodes(tmp_path / "far.json", room, snap_tolerance=1.5)[1].snapped) == 3
    with pytest.raises(TaskError, match="snap tolerance"):
        import_episodes(tmp_path / "near.json", room, snap_tolerance=-1)
