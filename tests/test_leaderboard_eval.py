"""Submission and held-out evaluation end to end on the real PointNav env (SAPIEN rendering, 32x32).

The child process builds ``tasks.make_env`` and the agent from the registry. Failure handling uses
test-only agent kinds defined here (importable in the spawned child by this module's name).
"""

from __future__ import annotations

import gzip
import importlib
import json
import math
import multiprocessing as mp
import pickle
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from agents.evaluate import checked_action
from benchmark.cli import main as cli_main
from leaderboard import (
    BenchmarkDef,
    EvalLimits,
    LeaderboardError,
    Manifest,
    Store,
    SubmissionRefused,
    leaderboard,
    prepare_benchmark,
    register_benchmark_def,
    register_kind,
    submit,
)
from scene_import import DistanceField, SceneBundle
from tasks.episodes import load_episodes, make_episodes

BENCH = BenchmarkDef("eval-test-v1", "quantico-0", "quantico", 0, n_episodes=2, episode_seed=7)
LIMITS = EvalLimits(episode_s=60, total_s=400, startup_s=300, progress=False)


class FieldAgent:
    """Descends the geodesic distance field of the goal it reads from ``pointgoal`` and its pose."""

    def __init__(self, navmap) -> None:
        self.nav, self.field, self.goal = navmap, None, None

    def act(self, obs):
        pos, yaw = obs["positions"][0].double().numpy(), float(obs["yaw"][0])
        rho, phi = obs["pointgoal"][0].tolist()
        goal = pos + rho * np.array([math.cos(yaw + phi), math.sin(yaw + phi)])
        if self.field is None or np.linalg.norm(goal - self.goal) > 0.3:
            self.field, self.goal = DistanceField(self.nav, goal), goal
        angles = yaw + np.deg2rad(np.arange(-180, 180, 10))
        ahead = self.field(pos + 0.25 * np.stack([np.cos(angles), np.sin(angles)], axis=1))
        err = (angles[int(np.argmin(np.nan_to_num(ahead, posinf=1e9)))] - yaw + math.pi) % (2 * math.pi) - math.pi
        return torch.tensor([0 if abs(err) < math.radians(5) else (1 if err > 0 else 2)])

    def reset(self, done_mask) -> None:
        self.field = None


class CrashingAgent:
    """Raises on its second action."""

    def __init__(self) -> None:
        self.calls = 0

    def act(self, obs):
        assert obs["rgb"].shape == (1, 32, 32, 3) and obs["rgb"].float().std() > 0  # a real rendered frame
        self.calls += 1
        if self.calls > 1:
            raise RuntimeError("agent exploded on purpose")
        return torch.zeros(1, dtype=torch.long)

    def reset(self, done_mask) -> None:
        """Stateless."""


class NaNAgent(CrashingAgent):
    def act(self, obs):
        return torch.full((1,), float("nan"))


class HangingAgent(CrashingAgent):
    def act(self, obs):
        time.sleep(3600)


class SpinningAgent(CrashingAgent):
    """Computes for 0.5 s of CPU time before every action."""

    def act(self, obs):
        end = time.process_time() + 0.5
        while time.process_time() < end:  # busy: the evaluator's CPU time runs
            continue
        return torch.zeros(1, dtype=torch.long)


class WritesMarker:
    """Unpickling this would call ``open(marker, 'w')``."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def field_agent(env, manifest, ctx):
    return FieldAgent(env.navmap)


def crashing_agent(env, manifest, ctx):
    return CrashingAgent()


def nan_agent(env, manifest, ctx):
    return NaNAgent()


def hanging_agent(env, manifest, ctx):
    return HangingAgent()


def spinning_agent(env, manifest, ctx):
    return SpinningAgent()


def _register_test_kinds() -> None:
    register_benchmark_def(BENCH)
    for kind in ("field", "crashing", "nan", "hanging", "spinning"):
        register_kind(f"test-{kind}", f"{__name__}:{kind}_agent")


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    _register_test_kinds()
    return tmp_path_factory.mktemp("lbdata")


def baseline(root, kind: str, seed: int = 0):
    """A manifest of agent kind ``kind``; the built-in baselines' as ``submit_baselines`` writes it."""
    from agents.baselines import BASELINE_VERSIONS, baseline_code_version

    folder = root / "subs" / f"{kind}-{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    version = baseline_code_version(kind) if kind in BASELINE_VERSIONS else ""
    Manifest(agent_kind=kind, seed=seed, sensor_width=32, sensor_height=32, code_version=version).save(
        folder / "manifest.json"
    )
    return folder


def test_submission_is_ranked_and_resubmission_is_recognised(root):
    out = submit(baseline(root, "oracle"), "oracle-astar", BENCH.name, root, limits=LIMITS)
    assert out.status == "ranked", out.message
    store = Store.open(root)
    rows = store.episodes(out.submission_id)
    assert len(rows) == 2 and [r["episode_id"] for r in rows] == ["0", "1"]
    assert min(r["success"] for r in rows) == 1.0 and min(r["spl"] for r in rows) > 0.8
    assert all(10 < r["steps"] < 500 and r["geodesic_distance"] > 1 for r in rows)
    sub = store.submissions(BENCH.name)[0]
    assert sub["episodes_sha256"] == store.benchmark(BENCH.name)["episodes_sha256"]
    trajs = store.trajectories(out.submission_id)
    assert len(trajs) == 2 and len(trajs[0]["xy"]) > 3
    again = submit(baseline(root, "oracle"), "oracle-again", BENCH.name, root, limits=LIMITS)
    assert again.status == "duplicate" and again.submission_id == out.submission_id
    assert len(store.submissions(BENCH.name)) == 1
    with pytest.raises(LeaderboardError, match="already used by another checkpoint"):
        submit(baseline(root, "test-field", seed=1), "oracle-astar", BENCH.name, root, limits=LIMITS)
    assert [e.name for e in leaderboard(store, BENCH.name)] == ["oracle-astar"]


def test_oracle_resubmitted_with_another_seed_is_the_same_entry(root):
    first = submit(baseline(root, "oracle"), "oracle-astar", BENCH.name, root, limits=LIMITS)
    again = submit(baseline(root, "oracle", seed=1), "oracle-seed1", BENCH.name, root, limits=LIMITS)
    assert again.status == "duplicate" and again.submission_id == first.submission_id
    assert [e.name for e in leaderboard(Store.open(root), BENCH.name)].count("oracle-seed1") == 0


@pytest.mark.parametrize(
    ("kind", "reason", "detail"),
    [
        ("test-crashing", "agent raised in act", "agent exploded on purpose"),
        pytest.param("test-nan", "NaN action", "NaN", marks=pytest.mark.slow),
    ],
)
def test_faulty_agent_yields_failure_record_and_board_is_untouched(root, kind, reason, detail):
    store = Store.open(root)
    before = [s["id"] for s in store.submissions()]
    out = submit(baseline(root, kind), f"bad-{kind}", BENCH.name, root, limits=LIMITS)
    assert out.status == "failed" and out.result.reason == reason and detail in out.result.detail
    fail = [f for f in store.failures() if f["id"] == out.failure_id][0]
    assert fail["reason"] == reason and fail["name"] == f"bad-{kind}" and fail["manifest"]["agent_kind"] == kind
    assert [s["id"] for s in store.submissions()] == before


@pytest.mark.slow
def test_agent_past_its_time_limit_is_killed(root):
    limits = EvalLimits(episode_s=3, total_s=400, startup_s=300, progress=False)
    out = submit(baseline(root, "test-hanging"), "sleepy", BENCH.name, root, limits=limits)
    # the parent's stall watch ended it (a sleeping agent uses no CPU time), not the overall limit (400 s) nor the
    # start-up one
    assert out.status == "failed" and out.result.reason == "episode time limit"
    assert out.result.detail == "episode 0: no step finished in 3 s"
    assert all(s["name"] != "sleepy" for s in Store.open(root).submissions())


@pytest.mark.slow
def test_an_evaluation_past_its_total_cpu_time_is_ended(root, monkeypatch):
    # a wide wall-clock backstop (600 s), so that a child starved of CPU on a loaded machine still meets its
    # CPU-time limit first (at 4x, a machine running three studies beside the suite ended it on wall time)
    monkeypatch.setattr(importlib.import_module("leaderboard.evaluate"), "WALL_FACTOR", 20.0)
    limits = EvalLimits(episode_s=300, total_s=30, startup_s=300, progress=False)
    out = submit(baseline(root, "test-spinning"), "spinner", BENCH.name, root, limits=limits)
    # the whole evaluation's limit counts the evaluator's CPU time (start-up included), so a loaded machine does
    # not end it early; its wall-clock backstop is WALL_FACTOR times longer
    assert out.status == "failed" and out.result.reason == "total time limit"
    assert "s of CPU time, past its 30 s" in out.result.detail
    assert all(s["name"] != "spinner" for s in Store.open(root).submissions())


def test_bad_input_is_refused_without_rows(root, tmp_path):
    store = Store.open(root)
    n_sub, n_fail = len(store.submissions()), len(store.failures())
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    evil.write_bytes(pickle.dumps({"actor_state_dict": WritesMarker(str(marker))}, protocol=2))
    evil.with_suffix(".json").write_text(json.dumps({"agent_kind": "policy"}))
    with pytest.raises(SubmissionRefused, match="not a weights-only checkpoint"):
        submit(evil, "evil", BENCH.name, root, limits=LIMITS)
    assert not marker.exists()
    with pytest.raises(LeaderboardError, match="unknown benchmark 'nope'"):
        submit(baseline(root, "random"), "r", "nope", root, limits=LIMITS)
    episodes = BENCH.episodes_path(root)
    original = episodes.read_bytes()
    doc = json.loads(gzip.decompress(original))
    doc["episodes"][0]["info"]["geodesic_distance"] += 1.0
    episodes.write_bytes(gzip.compress(json.dumps(doc).encode()))
    try:
        with pytest.raises(LeaderboardError, match="was changed"):
            submit(baseline(root, "random"), "r", BENCH.name, root, limits=LIMITS)
        episodes.unlink()
        with pytest.raises(LeaderboardError, match="are missing"):
            submit(baseline(root, "random"), "r", BENCH.name, root, limits=LIMITS)
    finally:
        episodes.write_bytes(original)
    assert (len(store.submissions()), len(store.failures())) == (n_sub, n_fail)
    # the CLI prints the same clear errors and exits 2
    assert cli_main(["submit", str(evil), "--name", "evil", "--benchmark", BENCH.name, "--data-root", str(root)]) == 2


@pytest.mark.slow
def test_checkpoint_for_another_observation_size_is_refused(root, tmp_path):
    from agents.perception import TwinVAE, make_config, save_checkpoint
    from tests.policy_fixtures import policy_checkpoint

    run = tmp_path / "run"
    run.mkdir()
    save_checkpoint(run / "vae.safetensors", TwinVAE(make_config("cpu")))  # a 64 px encoder
    policy_checkpoint(run / "model.pt", obs_dim=2 * 128 + 4)
    Manifest(agent_kind="policy", vae="vae.safetensors", checkpoint="model.pt", sensor_width=32, sensor_height=32).save(
        run / "manifest.json"
    )
    store = Store.open(root)
    counts = (len(store.submissions()), len(store.failures()))
    with pytest.raises(SubmissionRefused, match="another observation size"):
        submit(run, "wrong-size", BENCH.name, root, limits=LIMITS)
    assert (len(store.submissions()), len(store.failures())) == counts


def _submit_in_process(root: str, seed: int) -> None:
    _register_test_kinds()
    out = submit(baseline(Path(root), "test-field", seed=seed), f"field-seed{seed}", BENCH.name, root, limits=LIMITS)
    assert out.status == "ranked", out.message


@pytest.mark.slow
def test_two_concurrent_submit_processes_both_land(root):
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_submit_in_process, args=(str(root), seed)) for seed in (11, 12)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(600)
        assert p.exitcode == 0
    names = {s["name"] for s in Store.open(root).submissions(BENCH.name)}
    assert {"field-seed11", "field-seed12"} <= names


def test_invalid_actions_are_named():
    ok = checked_action(torch.tensor([2.0]), 1, 3)
    assert ok.dtype == torch.long and ok.tolist() == [2]
    cases = [
        (torch.tensor([float("nan")]), "NaN action"),
        (torch.tensor([3]), "valid actions are 0..2"),
        (torch.tensor([0.5]), "non-integer"),
        (torch.tensor([0, 1]), "shape"),
        ([0], "expected a torch tensor"),
        (torch.tensor([True]), "dtype"),
    ]
    for action, msg in cases:
        with pytest.raises(Exception, match=msg):
            checked_action(action, 1, 3)


def test_cli_leaderboard_table_and_site(root, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    assert cli_main(["leaderboard", "--data-root", str(root), "--benchmark", BENCH.name, "--failures"]) == 0
    out = capsys.readouterr().out
    assert "oracle-astar" in out and "SPL" in out and "agent raised in act" in out and "± " in out
    assert cli_main(["leaderboard", "--data-root", str(root), "--html", str(tmp_path / "site")]) == 0
    index = (tmp_path / "site" / "index.html").read_text()
    assert 'data-name="oracle-astar"' in index


@pytest.mark.slow
def test_cli_eval_prints_metrics_and_writes_episodes(root, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    out = tmp_path / "eval.json"
    args = [
        "eval",
        str(baseline(root, "test-field", seed=5)),
        "--benchmark",
        BENCH.name,
        "--episodes",
        "1",
        "--json",
        str(out),
        "--data-root",
        str(root),
    ]
    code = cli_main(args)
    captured = capsys.readouterr()
    assert code == 0, captured.err[-2000:]
    assert "spl" in captured.out
    data = json.loads(out.read_text())
    assert len(data["episodes"]) == 1 and data["episodes"][0]["success"] == 1.0
    assert all(s["name"] != "field-seed5" for s in Store.open(root).submissions())  # eval records nothing


@pytest.mark.slow
def test_default_benchmark_holds_500_held_out_episodes(tmp_path):
    store = Store.open(tmp_path)
    prepared = prepare_benchmark("pointnav-quantico-v1", store, tmp_path)
    assert prepared.n_episodes >= 500 and prepared.bench.scene == "quantico-0"
    assert store.benchmark("pointnav-quantico-v1")["episodes_sha256"] == prepared.episodes_sha256
    test = load_episodes(prepared.episodes_path)  # held out: no train episode among them
    train = make_episodes(SceneBundle.load("quantico-0", tmp_path), "train", 200, 0)
    pairs = {(tuple(np.round(e.start_xy, 3)), tuple(np.round(e.goal_xy, 3))) for e in test}
    assert not pairs & {(tuple(np.round(e.start_xy, 3)), tuple(np.round(e.goal_xy, 3))) for e in train}
    again = prepare_benchmark("pointnav-quantico-v1", store, tmp_path)  # reuses the file, same hash
    assert again.episodes_sha256 == prepared.episodes_sha256


# -- issue 15: what a hostile or unlucky user does to the board ------------------------------------------------------


def policy_run(folder: Path, **kw) -> Path:
    """A run folder as `benchmark run` writes it: a (random-init) 64 px VAE, a policy checkpoint, manifest.json."""
    from agents.perception import TwinVAE, make_config, save_checkpoint
    from benchmark.record import write_manifest
    from tests.policy_fixtures import policy_checkpoint

    folder.mkdir(parents=True, exist_ok=True)
    save_checkpoint(folder / "vae.safetensors", TwinVAE(make_config("cpu")))
    ckpt = policy_checkpoint(folder / "checkpoints" / "model_0.pt", obs_dim=2 * 128 + 4, **kw)
    write_manifest(folder, cpu_run_config(folder.name), ckpt, folder / "vae.safetensors", 100, 1.0, use_mu=True)
    return folder


def cpu_run_config(name: str):
    """The config of a cpu-preset SWP-10 run on the test benchmark's scene."""
    from benchmark.presets import get_preset
    from benchmark.run_config import RunConfig

    preset = get_preset("cpu")
    return RunConfig(name, "pointnav", "swp10", BENCH.scene, 0, "PointNav-v1", preset.budget, preset, "cached")


def test_nan_weights_are_recorded_as_a_failure_and_never_ranked(root, tmp_path):
    run = policy_run(tmp_path / "nan-run", nan_weights=True)
    out = submit(run, "nan-weights", BENCH.name, root, limits=LIMITS)
    assert out.status == "failed" and out.result.reason == "NaN action", out.message
    store = Store.open(root)
    assert all(s["name"] != "nan-weights" for s in store.submissions())
    assert any(f["name"] == "nan-weights" and f["reason"] == "NaN action" for f in store.failures())


def test_main_job_after_a_smoke_run_records_policy_and_baselines(root, tmp_path, monkeypatch):
    from benchmark import record
    from leaderboard import submit_baselines

    smoke = submit_baselines(BENCH.name, root, limits=EvalLimits(**{**vars(LIMITS), "max_episodes": 1}), sensor_size=32)
    assert [o.name for o in smoke] == ["random-1ep", "oracle-astar-1ep"]
    assert {o.status for o in smoke} == {"ranked"}
    again = submit_baselines(
        BENCH.name, root, limits=EvalLimits(**{**vars(LIMITS), "max_episodes": 1}), sensor_size=64
    )  # blind baselines: the sensor size changes nothing
    assert [(o.status, o.submission_id) for o in again] == [("duplicate", o.submission_id) for o in smoke]
    monkeypatch.setitem(record.TASK_BENCHMARKS, "pointnav", BENCH.name)
    run = policy_run(tmp_path / "main-run")
    cfg = cpu_run_config("main-run")
    board = record.record_run(run, cfg, root, episodes=2)
    assert board["status"] == "ranked" and not [b for b in board["baselines"] if "not submitted" in b]
    again = record.record_run(run, cfg, root, episodes=2)  # the run resumed after its entry was recorded
    assert again["status"] == "duplicate"
    assert again["episodes"] == board["episodes"] and again["trajectories"] == board["trajectories"]  # read back
    assert "episodes" not in record.record_run(run, cfg, root, episodes=1)  # another count: not this run's test
    names = {e.name for e in leaderboard(Store.open(root), BENCH.name)}
    assert {"main-run", "random", "oracle-astar", "random-1ep", "oracle-astar-1ep"} <= names
    resumed = policy_run(tmp_path / "resumed")  # the run resumed with a larger budget: a new checkpoint, same name
    assert record.record_run(resumed, cfg, root, episodes=2)["status"] == "ranked"
    names = {e.name for e in leaderboard(Store.open(root), BENCH.name)}
    assert {"main-run", "main-run-100"} <= names  # the earlier entry stays; the new one is named by its steps


def test_a_new_baseline_version_is_played_again_and_replaces_its_old_entry(root, tmp_path, monkeypatch):
    from agents import baselines
    from leaderboard import submit_baselines

    one = EvalLimits(**{**vars(LIMITS), "max_episodes": 1})
    monkeypatch.setitem(baselines.BASELINE_VERSIONS, "oracle", 1)
    old = {o.name: o for o in submit_baselines(BENCH.name, root, limits=one)}
    monkeypatch.setitem(baselines.BASELINE_VERSIONS, "oracle", 2)
    new = {o.name: o for o in submit_baselines(BENCH.name, root, limits=one)}
    assert new["random-1ep"].status == "duplicate"  # its version did not change
    oracle = new["oracle-astar-1ep"]
    assert oracle.status == "ranked" and oracle.replaced == 1 and "replaces 1 entry" in oracle.message
    assert oracle.sha256 != old["oracle-astar-1ep"].sha256
    entries = [s for s in Store.open(root).submissions(BENCH.name) if s["name"] == "oracle-astar-1ep"]
    assert [(s["id"], s["manifest"]["code_version"]) for s in entries] == [(oracle.submission_id, "baseline-oracle-v2")]
    with pytest.raises(LeaderboardError, match="already used"):  # the name stays the baseline's
        submit(policy_run(tmp_path / "user-run"), "oracle-astar-1ep", BENCH.name, root, limits=one)


def test_eval_pins_nothing_and_an_unusable_file_is_never_pinned(tmp_path, capsys):
    from scene_import import build_procedural
    from tasks.episodes import save_episodes

    _register_test_kinds()
    bundle = build_procedural(BENCH.family, BENCH.scene_seed, data_root=tmp_path)
    oracle = baseline(tmp_path, "oracle")
    common = ["--benchmark", BENCH.name, "--data-root", str(tmp_path)]
    wrong = make_episodes(bundle, BENCH.split, BENCH.n_episodes, BENCH.episode_seed)
    for ep in wrong:
        ep.scene_sha256 = "0" * 64  # episodes of another scene
    save_episodes(BENCH.episodes_path(tmp_path), wrong)
    assert cli_main(["eval", str(oracle), *common]) == 2
    assert "not pinned" in capsys.readouterr().err
    assert cli_main(["submit", str(oracle), "--name", "o", *common]) == 2
    assert Store.open(tmp_path).benchmark(BENCH.name) is None
    BENCH.episodes_path(tmp_path).unlink()
    assert cli_main(["eval", str(oracle), *common]) == 0  # makes the benchmark's file, plays it, records nothing
    capsys.readouterr()
    store = Store.open(tmp_path)
    assert store.benchmark(BENCH.name) is None and store.submissions() == []
