"""Held-out evaluation in a separate (spawned) process with per-episode and overall time limits.

The child builds the benchmark's env and the agent from the registry's factory for the manifest's
kind, plays every test episode greedily with the one evaluation loop (``agents.evaluate.play_episodes``, the
loop ``benchmark run`` uses in process) and streams one message per finished episode. A benchmark of several
homes is played home by home in its order, one home's env at a time, into one result. The parent
watches the clock: a child that raises, returns an invalid or NaN action, runs past a limit or dies
yields a failure (reason + detail) instead of results. What is the operator's or the submission's mistake (a
seed out of range, a total limit that runs out before the child is ready, files that do not fit together) is
raised instead, and nothing is recorded. The child dies with its parent (``astarnav_core.lifeline``).
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

from tqdm import tqdm

from agents.results import AgentFault, EvalResult, trace_of
from astarnav_core.errors import AstarNavError
from astarnav_core.lifeline import die_with_parent
from astarnav_core.seeds import check_seed

from .benchmarks import PreparedBenchmark
from .errors import LeaderboardError, SubmissionRefused
from .journal import EvalJournal
from .registry import get_kind, resolve
from .submission import Submission

__all__ = ["EvalLimits", "EvalResult", "evaluate", "waypoint_goals"]

HEARTBEAT_S = 5.0  # how often a playing child tells the parent it is alive (and how much CPU time it has used)
WALL_FACTOR = 4.0  # the whole evaluation's wall-clock backstop: this many times its CPU-time limit
EXIT_GRACE_S = 30.0  # how long a finished child may take to exit (close its env) before it is killed


@dataclass(frozen=True)
class EvalLimits:
    """Time limits (seconds) and how many episodes' trajectories to keep for plots."""

    # CPU seconds one episode may take in the evaluator (a 500-step episode, 8 played at once, takes ~120 s of a
    # 2-core CPU); the parent also ends a child that finishes no step for this many wall-clock seconds
    episode_s: float = 600.0
    # CPU seconds the evaluator's process may use in all (other jobs on the machine do not count against an agent);
    # the parent also ends it after WALL_FACTOR times this in wall-clock time
    total_s: float = 4 * 3600.0
    startup_s: float = 600.0
    keep_trajectories: int = 8
    max_episodes: int | None = None
    device: str = "cpu"
    progress: bool = True
    num_envs: int = 8  # episodes played at once for batched agent kinds (the results do not depend on it)

    MIN_EPISODE_S: ClassVar[float] = 1.0  # shorter limits fail every agent: the operator's mistake, refused
    MIN_TOTAL_S: ClassVar[float] = 10.0  # starting the child process and its env alone takes seconds

    def __post_init__(self) -> None:
        """Refuse limits no evaluation can meet, before anything is played or recorded."""
        floors = {"episode_s": self.MIN_EPISODE_S, "total_s": self.MIN_TOTAL_S, "startup_s": self.MIN_EPISODE_S}
        for key, floor in floors.items():
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise LeaderboardError(f"evaluation limit {key} = {value!r}: must be a number of seconds > 0")
            if value < floor:
                raise LeaderboardError(f"evaluation limit {key} = {value!r}: must be at least {floor:g} s")
        if self.max_episodes is not None and not (isinstance(self.max_episodes, int) and self.max_episodes >= 1):
            raise LeaderboardError(f"max_episodes = {self.max_episodes!r}: must be None (all) or >= 1")
        if isinstance(self.num_envs, bool) or not (isinstance(self.num_envs, int) and self.num_envs >= 1):
            raise LeaderboardError(f"num_envs = {self.num_envs!r}: must be >= 1")


class LimitTooShort(LeaderboardError):
    """The operator's total time limit ran out before the child was ready: refused, not blamed on the agent."""


class _Refused(Exception):
    """The submission itself is unusable (user error): no failure row, a clear error in the parent."""


def waypoint_goals(job: dict[str, Any], scene: str) -> dict[str, Any]:
    """``goal_provider`` for a WP-N agent on ``scene`` (its N A* waypoints, deterministic per episode), else
    nothing."""
    n = int(job["manifest"].get("eval_waypoints") or 0)
    if n == 0:
        return {}
    from curricula import WaypointCurriculum
    from scene_import.bundle import SceneBundle

    return {"goal_provider": WaypointCurriculum(SceneBundle.load(scene, job["data_root"]).navmap, n)}


def play_plan(prepared: PreparedBenchmark, n: int) -> list[dict[str, Any]]:
    """The homes the child plays, in benchmark order, each with its file and how many of its episodes: the first
    ``n`` of the benchmark (home by home)."""
    plan, left = [], n
    for scene, path, count in prepared.home_files():
        if left > 0:
            plan.append({"scene": scene, "episodes_path": str(path), "n": min(count, left)})
        left -= count
    return plan


def _child(conn: Any, job: dict[str, Any]) -> None:
    """Child process entry: build env and agent, play the episodes, stream results through ``conn``.

    It dies with the process that started it, even one killed outright (``kill -9`` of ``benchmark run``).
    """
    die_with_parent(job["parent_pid"])
    try:
        _play(conn, job)
    except _Refused as r:
        conn.send(("refused", str(r)))
    except AgentFault as f:
        conn.send(("fail", f.reason, f.detail))
    except BaseException as exc:  # everything the agent or env raises becomes a failure record
        conn.send(("fail", "crashed", trace_of(exc)))
    finally:
        conn.close()


@contextlib.contextmanager
def _loading() -> Iterator[None]:
    """While env and agent load: the operator's or the submission's mistakes are refused, the rest is a fault."""
    try:
        yield
    except AstarNavError as exc:
        raise _Refused(str(exc)) from exc
    except Exception as exc:
        raise AgentFault("load failed", trace_of(exc)) from exc


def _load(job: dict[str, Any], home: dict[str, Any], weights: dict[str, Any] | None) -> tuple[Any, Any]:
    """One home's env and the agent for it."""
    m = job["manifest"]
    with _loading():
        env = resolve(job["env_factory"])(
            scene=home["scene"],
            episodes=home["episodes_path"],
            split=job["split"],
            num_envs=job["num_envs"],
            sensor_width=m["sensor_width"],
            sensor_height=m["sensor_height"],
            data_root=job["data_root"],
            seed=job["seed"],
            obs_mode=job["obs_mode"],
            env_id=job["env_id"],
            **waypoint_goals(job, home["scene"]),
        )
        ctx = {
            "checkpoint": job["checkpoint"],
            "weights": weights,
            "folder": job["folder"],
            "device": job["device"],
            "data_root": job["data_root"],
        }
        agent = resolve(job["agent_factory"])(env, m, ctx)
    if home["n"] > len(env.episodes):
        raise AgentFault(
            "load failed",
            f"the env of {home['scene']} holds {len(env.episodes)} episodes, the benchmark needs {home['n']}",
        )
    return env, agent


def _play(conn: Any, job: dict[str, Any]) -> None:
    """Play the homes of ``job["homes"]`` in order, one env at a time (built, played, closed); every episode is
    streamed with its index in the benchmark, and with several homes its id is ``<home>/<episode id>``. The
    trajectories kept are the first home's."""
    import importlib

    import torch

    from .submission import load_weights

    torch.set_num_threads(1)
    with _loading():
        for module in job["imports"]:  # the modules that registered the env id (a spawned child starts bare)
            importlib.import_module(module)
        weights = load_weights(job["checkpoint"]) if job["checkpoint"] else None
    several, offset, ready = len(job["homes"]) > 1, 0, False
    for k, home in enumerate(job["homes"]):
        if offset + home["n"] <= job["first"]:  # a resumed evaluation: every episode of this home is done
            offset += home["n"]
            continue
        env, agent = _load(job, home, weights)
        conn.send(("alive",) if ready else ("ready", job["n_episodes"]))
        ready = True
        keep = job["keep_trajectories"] if k == 0 else 0
        _play_home(conn, job, env, agent, home, offset, several, keep, max(0, job["first"] - offset))
        if k + 1 < len(job["homes"]):  # closed before the next home's is built; the last closes as the child exits
            env.close()
        offset += home["n"]
    conn.send(("done",))


def _play_home(
    conn: Any,
    job: dict[str, Any],
    env: Any,
    agent: Any,
    home: dict[str, Any],
    offset: int,
    several: bool,
    keep: int,
    first: int,
) -> None:
    """One home's episodes from its ``first`` through the one evaluation loop, streamed to the parent with the
    CPU time used so far."""
    from agents.evaluate import play_episodes

    def send(k: int, ep: dict[str, Any], traj: dict[str, Any] | None) -> None:
        if several:
            ep = ep | {"episode_id": f"{home['scene']}/{ep['episode_id']}"}
        conn.send(("episode", offset + k, ep, traj, time.process_time()))

    # a non-train split plays the file's episodes in order (tasks.make_env); reset(seed) starts at ``first``
    play_episodes(env, agent, home["n"], job["seed"], keep, job["episode_s"], send, _Heartbeat(conn), first=first)


class _Heartbeat:
    """Tells the parent, at most every ``every_s`` seconds, that steps are still finishing."""

    def __init__(self, conn: Any, every_s: float = HEARTBEAT_S) -> None:
        self.conn, self.every_s, self.last = conn, every_s, time.monotonic()

    def __call__(self) -> None:
        now = time.monotonic()
        if now - self.last >= self.every_s:
            self.conn.send(("alive", time.process_time()))
            self.last = now


def evaluate(
    sub: Submission,
    prepared: PreparedBenchmark,
    limits: EvalLimits = EvalLimits(),
    seed: int = 0,
    journal: EvalJournal | None = None,
) -> EvalResult:
    """Evaluate a submission on a benchmark in a spawned child process; never raises for agent faults.
    ``journal``: the episodes an earlier, killed part of the same evaluation finished are kept, and the child
    plays from the next one (``leaderboard.journal``); each new episode is added to it."""
    from tasks.vector import env_class

    from .adapters import preflight

    check_seed(seed, "evaluation seed")
    kind = get_kind(sub.manifest.agent_kind)
    preflight(sub, prepared)  # what the parent can check from the files (e.g. VAE size vs policy inputs)
    env_module = env_class(prepared.bench.env_id).__module__  # an unknown env id is refused here, named
    n = prepared.n_episodes if limits.max_episodes is None else min(prepared.n_episodes, limits.max_episodes)
    job = {
        "env_factory": prepared.bench.env_factory,
        "agent_factory": kind.factory,
        "obs_mode": "rgb+depth" if kind.visual else "state_dict",  # pointgoal and heading only: no rendering
        "env_id": prepared.bench.env_id,
        "imports": [env_module],
        "homes": play_plan(prepared, n),
        "split": prepared.bench.split,
        "data_root": None if prepared.data_root is None else str(prepared.data_root),
        "manifest": sub.manifest.to_dict(),
        "checkpoint": None if sub.checkpoint is None else str(sub.checkpoint),
        "folder": str(sub.folder),
        "device": limits.device,
        "seed": seed,
        "n_episodes": n,
        "num_envs": max(1, min(limits.num_envs, n)) if kind.batched else 1,
        "episode_s": limits.episode_s,
        "keep_trajectories": limits.keep_trajectories,
        "parent_pid": os.getpid(),
    }
    result = EvalResult(ok=False)
    if journal is not None:
        result.episodes, result.trajectories = journal.load()
    job["first"] = len(result.episodes)
    if job["first"] >= n:  # every episode was finished before the kill
        result.ok, result.episodes = True, result.episodes[:n]
        return result
    ctx = mp.get_context("spawn")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, job), daemon=True, name="leaderboard-eval")
    start = time.monotonic()
    proc.start()
    send.close()
    desc = f"eval {prepared.bench.name}"
    bar = tqdm(total=n, initial=job["first"], desc=desc, unit="ep", disable=not limits.progress, leave=False)
    try:
        _watch(recv, proc, start, limits, result, bar, journal)
    finally:
        bar.close()
        if result.ok:  # a child that sent "done" exits by itself; killed, it would leak its semaphores
            proc.join(EXIT_GRACE_S)
        if proc.is_alive():
            proc.kill()
        proc.join(5)
        recv.close()
    result.seconds = time.monotonic() - start
    if result.ok and len(result.episodes) != n:
        result.ok, result.reason = False, "incomplete"
        result.detail = f"{len(result.episodes)} of {n} episodes finished"
    return result


def _watch(
    recv: Any, proc: Any, start: float, limits: EvalLimits, result: EvalResult, bar: tqdm, journal: EvalJournal | None
) -> None:
    """Receive the child's messages until done, failure, death or a time limit; the CPU time limit counts what
    the journal's earlier parts used."""
    ready, last, wall_s = False, time.monotonic(), WALL_FACTOR * limits.total_s
    before_s = journal.cpu_s if journal is not None else 0.0
    while True:
        now = time.monotonic()
        total_left = start + wall_s - now
        step_left = last + (limits.episode_s if ready else limits.startup_s) - now
        if min(total_left, step_left) <= 0 or not recv.poll(min(total_left, step_left)):
            if total_left <= step_left and not ready and wall_s < limits.startup_s:
                raise LimitTooShort(
                    f"the evaluation's total time limit ({wall_s:g} s of wall time) ran out before the env and agent "
                    f"were ready (they may take up to {limits.startup_s:g} s): not the agent's fault, nothing "
                    "recorded; give a longer --timeout"
                )
            if total_left <= step_left:
                result.reason, result.detail = "total time limit", f"evaluation ran past {wall_s:g} s of wall time"
            elif not ready:
                result.reason, result.detail = (
                    "startup time limit",
                    f"env/agent not ready in {limits.startup_s:g} s",
                )
            else:
                result.reason = "episode time limit"
                result.detail = f"episode {len(result.episodes)}: no step finished in {limits.episode_s:g} s"
            return
        try:
            msg = recv.recv()
        except EOFError:
            proc.join(5)
            result.reason = "crashed"
            result.detail = f"evaluation process died (exit code {proc.exitcode}) after {len(result.episodes)} episodes"
            return
        last = time.monotonic()
        if msg[0] == "alive" and len(msg) > 1 and before_s + msg[1] > limits.total_s:
            result.reason = "total time limit"
            result.detail = f"evaluation used {before_s + msg[1]:.0f} s of CPU time, past its {limits.total_s:g} s"
            return
        if msg[0] == "ready":
            ready = True
        elif msg[0] == "episode":
            result.episodes.append(msg[2])
            if msg[3] is not None:
                result.trajectories.append(msg[3])
            if journal is not None:
                journal.append(msg[1], msg[2], msg[3], before_s + msg[4])
            bar.update(1)
        elif msg[0] == "refused":
            raise SubmissionRefused(msg[1])
        elif msg[0] == "fail":
            result.reason, result.detail = msg[1], msg[2]
            return
        elif msg[0] == "done":
            result.ok = True
            return
