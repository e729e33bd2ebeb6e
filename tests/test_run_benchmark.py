"""``benchmark run --benchmark NAME``: a run tested and ranked on a benchmark of homes it never trained in (the
shape of ``pointnav-unseen-v1``, on two cheap procedural homes), its training home tested beside it; bad names
refused in one line, and ``--resume`` keeps the run's benchmark."""

from __future__ import annotations

import json

import pytest
import torch

from agents.policy import latest_checkpoint
from benchmark.cli import main as cli_main
from benchmark.machine import this_machine
from benchmark.rundir import HEARTBEAT
from leaderboard import BenchmarkDef, Store, leaderboard
from leaderboard.benchmarks import _BENCHMARKS, register_benchmark_def

HOMES = ("quantico-93", "quantico-94")
BENCH = BenchmarkDef("unseen-run-test-v1", HOMES[0], "quantico", 93, n_episodes=1, episode_seed=3, held_out_homes=HOMES)
RUN = "pointnav-swp10-quantico-1-smoke-s0"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module", autouse=True)
def registered():
    register_benchmark_def(BENCH)
    yield
    _BENCHMARKS.pop(BENCH.name)


def one_line_error(argv: list[str], capsys) -> str:
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_an_unknown_benchmark_is_refused_before_anything_is_written(tmp_path, capsys):
    root = tmp_path / "data"
    err = one_line_error(["run", "--preset", "smoke", "--benchmark", "nowhere-v1", "--data-root", str(root)], capsys)
    assert "unknown benchmark 'nowhere-v1'; known:" in err and "pointnav-unseen-v1" in err
    assert not (root / "runs").exists() or not any((root / "runs").iterdir())


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A data root holding RUN: trained in quantico-1, tested on BENCH and in its own home."""
    root = tmp_path_factory.mktemp("bench") / "data"
    argv = ["run", "--preset", "smoke", "--scene", "quantico-1", "--benchmark", BENCH.name, "--data-root", str(root)]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        assert cli_main(argv) == 0
    finally:
        torch.set_num_threads(threads)
    return root


@pytest.mark.slow
def test_a_run_is_tested_on_the_benchmark_it_names_and_in_its_own_home(trained, capsys):
    root = trained
    run_dir = root / "runs" / RUN
    assert json.loads((run_dir / "config.json").read_text())["benchmark"] == BENCH.name
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert [e["episode_id"] for e in metrics["test_episodes"]] == [f"{home}/0" for home in HOMES]
    assert metrics["leaderboard"]["benchmark"] == BENCH.name and metrics["leaderboard"]["status"] == "ranked"
    assert list(metrics["test_homes"]) == ["quantico-1"] and metrics["test_homes"]["quantico-1"]["episodes"] == 2
    assert "episodes_per_home" not in metrics["train"]  # one training home
    assert metrics["machine"] == this_machine().to_dict()  # what `benchmark report` names beside the numbers
    assert (run_dir / HEARTBEAT).stat().st_mtime == 0  # beaten while it trained and evaluated, stopped at the end
    with Store.open(root) as store:
        rows = {e.name: e for e in leaderboard(store, BENCH.name)}
    assert set(rows) == {RUN, "random", "oracle-astar"}
    assert rows[RUN].homes == ["quantico-1"] and rows[RUN].trained_on == "quantico-1"
    capsys.readouterr()
    err = one_line_error(
        ["run", "--resume", RUN, "--benchmark", "pointnav-quantico-v1", "--data-root", str(root)], capsys
    )
    assert "--benchmark pointnav-quantico-v1 contradicts the run's benchmark 'unseen-run-test-v1'" in err


@pytest.mark.slow
def test_a_run_reuses_a_finished_runs_training_checked_and_only_evaluates(trained, capsys):
    root = trained
    source = root / "runs" / RUN
    base = ["run", "--preset", "smoke", "--scene", "quantico-1", "--data-root", str(root)]
    err = one_line_error([*base, "--seed", "1", "--name", "other-seed", "--trained-by", RUN], capsys)
    assert f"--trained-by {RUN}: it trained with other seed" in err
    assert not (root / "runs" / "other-seed").exists()  # refused before training: nothing left behind
    err = one_line_error([*base, "--name", "no-source", "--trained-by", "no-such-run"], capsys)
    assert "--trained-by 'no-such-run': neither a run folder nor a run name here" in err
    assert cli_main([*base, "--name", "reused", "--trained-by", str(source)]) == 0
    run_dir = root / "runs" / "reused"
    last = latest_checkpoint(source / "checkpoints")
    assert [p.name for p in (run_dir / "checkpoints").glob("*.pt")] == [last.name]
    assert (run_dir / "checkpoints" / last.name).read_bytes() == last.read_bytes()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    theirs = json.loads((source / "metrics.json").read_text())
    assert metrics["train"]["trained_by"] == RUN and metrics["train"]["episodes"] == theirs["train"]["episodes"]
    assert metrics["train"]["iterations"] == theirs["train"]["iterations"]
    assert json.loads((run_dir / "manifest.json").read_text())["extra"]["trained_by"] == RUN
    # the same policy on the same episodes: its test in quantico-1 is the source's test of its training home
    mine, home = metrics["test"], theirs["test_homes"]["quantico-1"]
    assert {k: mine[k] for k in ("spl", "success", "episodes")} == {k: home[k] for k in ("spl", "success", "episodes")}
