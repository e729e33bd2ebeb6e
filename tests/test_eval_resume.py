"""An evaluation killed part way resumes from its journal (``leaderboard.journal``) and records exactly what
one played straight through records: the real evaluator, env and agents, a journal as the parent writes it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from leaderboard import BenchmarkDef, EvalLimits, Store, evaluate, prepare_benchmark, register_benchmark_def, submit
from leaderboard.journal import EvalJournal
from leaderboard.submission import load_submission
from leaderboard.submit import evaluation_key
from tests.test_leaderboard_eval import baseline

BENCH = BenchmarkDef("resume-test-v1", "quantico-0", "quantico", 0, n_episodes=6, episode_seed=11)
LIMITS = EvalLimits(episode_s=60, total_s=600, startup_s=300, progress=False, num_envs=4)


def plain(obj):
    return json.loads(json.dumps(obj, default=lambda v: v.item()))


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A data root with the benchmark, the oracle's submission and its evaluation played straight through."""
    register_benchmark_def(BENCH)
    root = tmp_path_factory.mktemp("resume")
    sub = load_submission(baseline(root, "oracle"))
    with Store.open(root) as store:
        prepared = prepare_benchmark(BENCH.name, store, root)
    whole = evaluate(sub, prepared, LIMITS)
    assert whole.ok and len(whole.episodes) == BENCH.n_episodes
    return root, sub, prepared, whole


def journal_of(root, sub, prepared, seed: int = 0) -> EvalJournal:
    return EvalJournal.for_evaluation(root, evaluation_key(sub.sha256, BENCH.name, prepared, LIMITS, seed))


def test_a_resumed_evaluation_plays_only_the_rest_and_equals_one_played_through(setup):
    root, sub, prepared, whole = setup
    journal = journal_of(root, sub, prepared)
    journal.load()
    for i in range(3):  # what the parent had written when it was killed: 3 episodes, a trajectory each
        journal.append(i, whole.episodes[i], whole.trajectories[i], 1.5 * (i + 1))
    with open(journal.path, "a") as fh:
        fh.write('{"index": 3, "episode": {"spl": 0.')  # the line the kill cut short
    resumed = evaluate(sub, prepared, LIMITS, journal=journal)
    assert resumed.ok and journal.cpu_s == 4.5
    assert plain(resumed.episodes) == plain(whole.episodes)
    assert plain(resumed.trajectories) == plain(whole.trajectories)
    lines = journal.path.read_text().splitlines()
    assert len(lines) == 1 + BENCH.n_episodes  # the key, then each episode once: the torn line was dropped
    assert [json.loads(line)["index"] for line in lines[1:]] == list(range(BENCH.n_episodes))
    journal.discard()


def test_a_journal_of_another_evaluation_is_started_afresh(setup):
    root, sub, prepared, whole = setup
    other = journal_of(root, sub, prepared, seed=5)  # another seed: another key and file
    other.load()
    other.append(0, {"episode_id": "0", "spl": 1.0}, None, 1.0)
    mine = EvalJournal(other.path, journal_of(root, sub, prepared).key)  # the same file read under this key
    assert mine.load() == ([], []) and mine.cpu_s == 0.0
    assert len(other.path.read_text().splitlines()) == 1  # rewritten as this evaluation's, with nothing in it
    done = journal_of(root, sub, prepared)
    done.load()
    for i, ep in enumerate(whole.episodes):
        done.append(i, ep, whole.trajectories[i] if i < len(whole.trajectories) else None, 1.0)
    again = evaluate(sub, prepared, LIMITS, journal=done)  # every episode was done: no child is started
    assert again.ok and plain(again.episodes) == plain(whole.episodes)
    other.discard()
    done.discard()


def _submit(root: str) -> None:  # pragma: no cover - runs in a child process that the test kills
    from pathlib import Path

    from tests.test_leaderboard_eval import _register_test_kinds

    _register_test_kinds()
    register_benchmark_def(BENCH)
    submit(baseline(Path(root), "test-field"), "field-resumed", BENCH.name, root, limits=LIMITS)


@pytest.mark.slow
def test_submit_killed_mid_evaluation_resumes_and_removes_its_journal(setup):
    """A rendered agent, one episode at a time: ``kill -9`` of the submit and its evaluation child after two
    episodes, then the same submit again finishes the rest and records what one played through records."""
    from tests.test_leaderboard_eval import _register_test_kinds

    _register_test_kinds()
    root = setup[0]
    sub = load_submission(baseline(root, "test-field"))
    with Store.open(root) as store:
        prepared = prepare_benchmark(BENCH.name, store, root)
    journal = journal_of(root, sub, prepared)
    code = f"import sys; sys.path.insert(0, {os.getcwd()!r}); from tests.test_eval_resume import _submit; "
    proc = subprocess.Popen([sys.executable, "-c", code + f"_submit({str(root)!r})"], start_new_session=True)
    try:
        deadline = time.time() + 300
        while time.time() < deadline and not (journal.path.is_file() and journal.path.read_text().count("\n") >= 3):
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)  # the submit and its evaluation child, mid-evaluation
    finally:
        proc.wait(30)
    played = journal.path.read_text().count("\n") - 1
    assert 2 <= played < BENCH.n_episodes, "the kill came too late to test a resume"
    out = submit(baseline(root, "test-field"), "field-resumed", BENCH.name, root, limits=LIMITS)
    assert out.status == "ranked", out.message
    assert not journal.path.exists() and not journal.path.parent.exists()  # recorded: the journal is gone
    whole = evaluate(sub, prepared, LIMITS)  # the same evaluation straight through, no journal
    with Store.open(root) as store:
        rows = store.episodes(out.submission_id)
    assert [r["episode_id"] for r in rows] == [e["episode_id"] for e in whole.episodes]
    assert [r["spl"] for r in rows] == pytest.approx([e["spl"] for e in whole.episodes], abs=1e-9)
    assert [r["steps"] for r in rows] == [e["steps"] for e in whole.episodes]


def test_an_in_process_test_killed_part_way_resumes_from_its_journal(tmp_path):
    """``agents.evaluate.evaluate`` with a journal (a run's training-home test): a second call after a kill plays
    only the episodes the journal lacks and returns what one played straight through returns."""
    from agents.baselines import OracleAgent
    from agents.evaluate import evaluate as evaluate_here
    from scene_import import build_procedural
    from tasks import make_env, make_episodes

    bundle = build_procedural("quantico", 0, data_root=tmp_path)
    env = make_env(
        bundle.name, make_episodes(bundle, "val", 4, seed=3), "val", data_root=tmp_path, obs_mode="state_dict"
    )
    env.max_episode_steps = 80
    try:
        whole = evaluate_here(env, OracleAgent(bundle.navmap), 4, progress=False, keep_trajectories=2)
        journal = EvalJournal(tmp_path / "test_journals" / "home.jsonl", {"checkpoint_sha256": "abc", "episodes": 4})
        journal.load()
        journal.append(0, plain(whole.episodes[0]), plain(whole.trajectories[0]), 0.0)  # killed after episode 0
        played = []
        resumed = evaluate_here(env, Counting(OracleAgent(bundle.navmap), played), 4, progress=False,
                                keep_trajectories=2, journal=journal)  # fmt: skip
        assert plain(resumed.episodes) == plain(whole.episodes)
        assert plain(resumed.trajectories) == plain(whole.trajectories) and len(resumed.trajectories) == 2
        lines = journal.path.read_text().splitlines()
        assert [json.loads(line)["index"] for line in lines[1:]] == [0, 1, 2, 3]  # each episode once
        again = evaluate_here(env, Counting(OracleAgent(bundle.navmap), played := []), 4, progress=False,
                              keep_trajectories=2, journal=journal)  # fmt: skip
        assert played == [] and plain(again.episodes) == plain(whole.episodes)  # all done: nothing played
        other = EvalJournal(journal.path, {"checkpoint_sha256": "def", "episodes": 4})  # another checkpoint's
        assert other.load() == ([], [])
    finally:
        env.close()


class Counting:
    """An agent that records each step it is asked for (``played``), then acts as ``agent`` does."""

    def __init__(self, agent, played: list) -> None:
        self.agent, self.played = agent, played

    def act(self, obs):
        self.played.append(1)
        return self.agent.act(obs)

    def reset(self, done_mask) -> None:
        self.agent.reset(done_mask)
