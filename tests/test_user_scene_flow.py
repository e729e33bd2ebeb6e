"""One flow on a user's own scene: ``leaderboard add NAME --scene S``, then ``run --scene S`` is ranked on NAME
beside the random and A* oracle baselines, as a run on quantico-0 is on pointnav-quantico-v1."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmark.cli import main as cli_main
from benchmark.record import benchmark_choice_line, benchmark_for, benchmarks_for
from leaderboard import Store, leaderboard
from scene_import import import_mesh
from tests.scene_fixtures import two_rooms


@pytest.fixture(scope="module")
def two_benchmarks(tmp_path_factory) -> Path:
    """A data root with an imported two-room mesh carrying two added benchmarks (3 episodes each)."""
    root = tmp_path_factory.mktemp("data")
    two_rooms(door_width=0.9).export(root / "two-rooms.glb")
    import_mesh(root / "two-rooms.glb", "two-rooms", data_root=root)
    for name in ("rooms-b-v1", "rooms-a-v1"):
        args = ["leaderboard", "add", name, "--scene", "two-rooms", "--episodes", "3", "--data-root", str(root)]
        assert cli_main(args) == 0
    return root


def test_a_scene_with_two_added_benchmarks_counts_for_the_first_by_name(two_benchmarks):
    root = two_benchmarks
    assert benchmarks_for("pointnav", "two-rooms", root=root) == ["rooms-a-v1", "rooms-b-v1"]
    assert benchmark_for("pointnav", "two-rooms", root=root) == "rooms-a-v1"
    line = benchmark_choice_line("pointnav", "two-rooms", "PointNav-v1", root)
    assert line and "counts for rooms-a-v1" in line and "also has rooms-b-v1" in line
    assert benchmark_for("pointnav", "two-rooms") is None  # no data root: the built-in benchmarks only
    assert benchmark_for("pointnav", "two-rooms", "PointNav-Other-v1", root) is None  # another env id: none
    assert benchmark_for("pointnav", "quantico-0", root=root) == "pointnav-quantico-v1"  # the task's own first


@pytest.mark.slow
def test_a_run_on_a_users_scene_is_ranked_on_its_added_benchmark_with_baselines(tmp_path, capsys):
    root = tmp_path / "data"
    common = ["--data-root", str(root)]
    assert cli_main(["scenes", "build", "--family", "quantico", "--seed", "3", "--name", "my-flat", *common]) == 0
    assert cli_main(["leaderboard", "add", "my-flat-v1", "--scene", "my-flat", "--episodes", "4", *common]) == 0
    run = ["run", "--scene", "my-flat", "--preset", "smoke", "--budget", "512", "--name", "mine", *common]
    assert cli_main(run) == 0
    out = capsys.readouterr().out
    assert "leaderboard my-flat-v1:" in out
    metrics = json.loads((root / "runs" / "mine" / "metrics.json").read_text())
    assert metrics["leaderboard"]["benchmark"] == "my-flat-v1"
    assert metrics["leaderboard"]["status"] in ("ranked", "partial")
    with Store.open(root) as store:
        entries = leaderboard(store, "my-flat-v1")
    assert sorted(e.kind for e in entries) == ["oracle", "policy", "random"]
    assert "mine" in {e.name for e in entries} and {e.benchmark for e in entries} == {"my-flat-v1"}
    assert cli_main(["leaderboard", "--benchmark", "my-flat-v1", *common]) == 0
    board = capsys.readouterr().out
    assert all(name in board for name in ("mine", "random", "oracle"))
