"""A benchmark's headroom (oracle SPL minus plain PointNav's at the cpu budget) from the board's own entries."""

from __future__ import annotations

import numpy as np
import pytest

from benchmark.cli import main as cli_main
from leaderboard import leaderboard
from leaderboard.headroom import headroom
from leaderboard.store import Store
from tests.test_leaderboard_store import BENCH, SHA_EP, make_store, manifest, rows


def add(store: Store, name: str, sha: str, man: dict, p: float, s: float, n: int = 200, seed: int = 0) -> float:
    data = rows(np.random.default_rng(seed), n, p, s)
    store.add_submission(name, sha * 64, BENCH, SHA_EP, man, data, 1.0)
    return float(np.mean([r["spl"] for r in data]))


def test_headroom_is_the_oracle_minus_the_mean_of_plain_pointnav_runs(tmp_path, capsys):
    store = make_store(tmp_path / "lb.sqlite")
    assert headroom(leaderboard(store, BENCH), BENCH).value is None
    oracle = add(store, "oracle-astar", "a", {"agent_kind": "oracle"}, 1.0, 0.98)
    line = headroom(leaderboard(store, BENCH), BENCH).line()
    assert line == "headroom unknown: the board has no full entry of a plain PointNav run (cpu preset)"
    plain = [
        add(store, f"plain-s{i}", h, manifest(curriculum="pointnav", preset="cpu"), 0.8, 0.7, seed=i)
        for i, h in enumerate("bc")
    ]
    # none of these counts: another curriculum, another preset, a partial entry, a policy tested with waypoints
    add(store, "swp", "d", manifest(curriculum="swp10", preset="cpu"), 0.99, 0.95)
    add(store, "smoke", "e", manifest(curriculum="pointnav", preset="smoke"), 0.1, 0.1)
    add(store, "short", "f", manifest(curriculum="pointnav", preset="cpu"), 0.1, 0.1, n=20)
    add(store, "wp", "0", manifest(curriculum="pointnav", preset="cpu", eval_waypoints=4), 0.1, 0.1)
    room = headroom(leaderboard(store, BENCH), BENCH)
    assert room.plain_runs == 2 and room.oracle_spl == pytest.approx(oracle)
    assert room.value == pytest.approx(oracle - np.mean(plain))
    assert room.line().startswith(f"headroom {oracle - np.mean(plain):+.3f} SPL: A* oracle {oracle:.3f}")
    assert "(mean of 2 runs)" in room.line() and "training homes" not in room.line()
    four = add(store, "plain-x4", "7", manifest(curriculum="pointnav", preset="cpu", trained_on=list("wxyz")), 0.9, 0.9)
    room = headroom(leaderboard(store, BENCH), BENCH)  # trained in 4 homes: beside the figure, not in it
    assert room.plain_runs == 2 and room.value == pytest.approx(oracle - np.mean(plain))
    assert room.line().endswith(f"; plain PointNav {four:.3f} in 4 training homes (1 run)")
    store.close()
    # the CLI table shows it under the benchmark's entries
    assert cli_main(["leaderboard", "--db", str(tmp_path / "lb.sqlite")]) == 0
    assert room.line() in capsys.readouterr().out.replace("\n", " ")
