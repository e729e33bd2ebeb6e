"""Held-out evaluation in a separate (spawned) process with per-episode and overall time limits.

The child builds the benchmark's env and the agent from the registry's factory for the manifest's
kind, plays every test episode greedily and streams one message per finished episode. The parent
watches the clock: a child that raises, returns an invalid or NaN action, runs past a limit or dies
yields a failure (reason + detail) instead of results.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

from tqdm import tqdm

from scene_import.errors import AstarNavError

from .benchmarks import PreparedBenchmark
from .errors import LeaderboardError, SubmissionRefused
from .registry import get_kind, resolve
from .store import METRICS
from .submission import Submission


@dataclass(frozen=True)
class EvalLimits:
    """Time limits (seconds) and how many episodes' trajectories to keep for plots."""

    episode_s: float = 120.0
    total_s: float = 4 * 3600.0
    startup_s: float = 600.0
    keep_trajectories: int = 8
    max_episodes: int | None = None
    device: str = "cpu"
    progress: bool = True

    def __post_init__(self) -> None:
        """Refuse limits no evaluation can meet, before anything is played or recorded."""
        for key in ("episode_s", "total_s", "startup_s"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise LeaderboardError(f"evaluation limit {key} = {value!r}: must be a number of seconds > 0")
        if self.max_episodes is not None and not (isinstance(self.max_episodes, int) and self.max_episodes >= 1):
            raise LeaderboardError(f"max_episodes = {self.max_episodes!r}: must be None (all) or >= 1")


@dataclass
class EvalResult:
    ok: bool
    episodes: list[dict[str, Any]] = field(default_factory=list)
    trajectories: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0
    reason: str = ""
    detail: str = ""


class _Failure(Exception):
    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason, self.detail = reason, detail


class _Refused(Exception):
    """The submission itself is unusable (user error): no failure row, a clear error in the parent."""


def check_action(action: Any, num_envs: int, num_actions: int):
    """A LongTensor (N,) in range, or _Failure naming what is wrong (NaN, shape, type, range)."""
    import torch

    if not isinstance(action, torch.Tensor):
        raise _Failure("invalid action", f"act() returned {type(action).__name__}, expected a torch tensor")
    if action.is_floating_point():
        if torch.isnan(action).any():
            raise _Failure("NaN action", f"act() returned NaN: {action.tolist()}")
        if not torch.equal(action, action.round()):
            raise _Failure("invalid action", f"act() returned non-integer actions {action.tolist()}")
    elif action.dtype == torch.bool or action.is_complex():
        raise _Failure("invalid action", f"act() returned dtype {action.dtype}")
    if tuple(action.shape) != (num_envs,):
        raise _Failure(
            "invalid action", f"act() returned shape {tuple(action.shape)}, expected ({num_envs},)"
        )
    action = action.long()
    if bool(((action < 0) | (action >= num_actions)).any()):
        raise _Failure(
            "invalid action", f"act() returned {action.tolist()}, valid actions are 0..{num_actions - 1}"
        )
    return action


def with_pose(obs: dict[str, Any], info: dict[str, Any]) -> dict[str, Any]:
    """The observation plus the agent pose (``positions``, ``yaw`` from ``info``), which the oracle reads."""
    return {**obs, **{k: info[k] for k in ("positions", "yaw") if k in info}}


def next_pose(env: Any, info: dict[str, Any], k: int) -> dict[str, Any]:
    """The pose at the start of auto-reset episode ``k`` (the step's ``info`` holds the finished one's)."""
    import torch

    pose = {key: info[key] for key in ("positions", "yaw") if key in info}
    if "next_positions" in info:
        pose["positions"] = info["next_positions"]
    ep = env.episodes[k % len(env.episodes)]
    if "yaw" in pose and hasattr(ep, "start_yaw"):
        pose["yaw"] = torch.full_like(pose["yaw"], float(ep.start_yaw))
    return pose


def waypoint_goals(job: dict[str, Any]) -> dict[str, Any]:
    """``goal_provider`` for a WP-N agent (its N A* waypoints, deterministic per episode), else nothing."""
    n = int(job["manifest"].get("eval_waypoints") or 0)
    if n == 0:
        return {}
    from curricula import WaypointCurriculum
    from scene_import.bundle import SceneBundle

    return {"goal_provider": WaypointCurriculum(SceneBundle.load(job["scene"], job["data_root"]).navmap, n)}


def _child(conn: Any, job: dict[str, Any]) -> None:
    """Child process entry: build env and agent, play the episodes, stream results through ``conn``."""
    try:
        _play(conn, job)
    except _Refused as r:
        conn.send(("refused", str(r)))
    except _Failure as f:
        conn.send(("fail", f.reason, f.detail))
    except BaseException as exc:  # everything the agent or env raises becomes a failure record
        conn.send(("fail", "crashed", "".join(traceback.format_exception(exc))[-4000:]))
    finally:
        conn.close()


def _play(conn: Any, job: dict[str, Any]) -> None:
    import torch

    from .submission import load_weights

    torch.set_num_threads(1)
    m = job["manifest"]
    try:
        env = resolve(job["env_factory"])(
            scene=job["scene"],
            episodes=job["episodes_path"],
            split=job["split"],
            num_envs=1,
            sensor_width=m["sensor_width"],
            sensor_height=m["sensor_height"],
            data_root=job["data_root"],
            seed=job["seed"],
            obs_mode=job["obs_mode"],
            **waypoint_goals(job),
        )
        weights = load_weights(job["checkpoint"]) if job["checkpoint"] else None
        ctx = {
            "checkpoint": job["checkpoint"],
            "weights": weights,
            "folder": job["folder"],
            "device": job["device"],
            "data_root": job["data_root"],
        }
        agent = resolve(job["agent_factory"])(env, m, ctx)
    except AstarNavError as exc:
        raise _Refused(str(exc)) from exc
    except Exception as exc:
        raise _Failure("load failed", "".join(traceback.format_exception(exc))[-4000:]) from exc
    n = job["n_episodes"]
    if n > len(env.episodes):
        raise _Failure("load failed", f"the env holds {len(env.episodes)} episodes, the benchmark needs {n}")
    conn.send(("ready", n))

    def call(what: str, fn: Any, *args: Any) -> Any:
        try:
            return fn(*args)
        except Exception as exc:
            detail = "".join(traceback.format_exception(exc))[-4000:]
            raise _Failure(f"agent raised in {what}", detail) from exc

    # a non-train split plays the file's episodes in order (tasks.make_env); reset(seed) starts at the first
    obs, info = env.reset(seed=job["seed"])
    obs = with_pose(obs, info)
    call("reset", agent.reset, torch.ones(env.num_envs, dtype=torch.bool))
    path = [info["positions"][0].tolist()] if "positions" in info else []
    yaws = [float(info["yaw"][0])] if "yaw" in info else []  # poses and actions: enough to film the episode
    actions: list[int] = []
    k, t0 = 0, time.monotonic()
    while k < n:
        with torch.no_grad():
            action = call("act", agent.act, obs)
        action = check_action(action, env.num_envs, env.num_actions)
        actions.append(int(action[0]))
        obs, _reward, _term, _trunc, info = env.step(action)
        if time.monotonic() - t0 > job["episode_s"]:
            raise _Failure("episode time limit", f"episode {k} ran past {job['episode_s']:g} s")
        if "positions" in info:
            path.append(info["positions"][0].tolist())
        if "yaw" in info:
            yaws.append(float(info["yaw"][0]))
        mask = info.get("done_mask")
        if "episode" not in info or mask is None or not bool(mask[0]):
            obs = with_pose(obs, info)
            continue
        ep = {key: float(info["episode"][key][0]) for key in METRICS}
        bad = [key for key, v in ep.items() if not math.isfinite(v)]
        if bad:
            raise _Failure("NaN metric", f"episode {k}: env reported non-finite {bad}")
        finished = info["episode"].get("episode_index")  # info["episode_index"] is the next episode's
        index = int(finished[0]) if finished is not None else k % len(env.episodes)
        ep["episode_id"] = str(getattr(env.episodes[index], "episode_id", index))
        traj = None
        if k < job["keep_trajectories"]:
            goal = getattr(env.episodes[index], "goal_xy", None)
            traj = {"episode": index, "xy": path, "goal": None if goal is None else [float(v) for v in goal]}
            traj.update(yaw=yaws, actions=actions)
        conn.send(("episode", k, ep, traj))
        k += 1
        obs = with_pose(obs, next_pose(env, info, k))
        call("reset", agent.reset, mask)
        path = [obs["positions"][0].tolist()] if "positions" in obs else []
        yaws, actions = ([float(obs["yaw"][0])] if "yaw" in obs else []), []
        t0 = time.monotonic()
    conn.send(("done",))


def evaluate(
    sub: Submission, prepared: PreparedBenchmark, limits: EvalLimits = EvalLimits(), seed: int = 0
) -> EvalResult:
    """Evaluate a submission on a benchmark in a spawned child process; never raises for agent faults."""
    kind = get_kind(sub.manifest.agent_kind)
    n = prepared.n_episodes if limits.max_episodes is None else min(prepared.n_episodes, limits.max_episodes)
    job = {
        "env_factory": prepared.bench.env_factory,
        "agent_factory": kind.factory,
        "obs_mode": "rgb+depth" if kind.visual else "state_dict",  # pointgoal and heading only: no rendering
        "scene": prepared.bench.scene,
        "episodes_path": str(prepared.episodes_path),
        "split": prepared.bench.split,
        "data_root": None if prepared.data_root is None else str(prepared.data_root),
        "manifest": sub.manifest.to_dict(),
        "checkpoint": None if sub.checkpoint is None else str(sub.checkpoint),
        "folder": str(sub.folder),
        "device": limits.device,
        "seed": seed,
        "n_episodes": n,
        "episode_s": limits.episode_s,
        "keep_trajectories": limits.keep_trajectories,
    }
    ctx = mp.get_context("spawn")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, job), daemon=True, name="leaderboard-eval")
    start = time.monotonic()
    proc.start()
    send.close()
    result = EvalResult(ok=False)
    bar = tqdm(
        total=n, desc=f"eval {prepared.bench.name}", unit="ep", disable=not limits.progress, leave=False
    )
    try:
        _watch(recv, proc, start, limits, result, bar)
    finally:
        bar.close()
        if proc.is_alive():
            proc.kill()
        proc.join(5)
        recv.close()
    result.seconds = time.monotonic() - start
    if result.ok and len(result.episodes) != n:
        result.ok, result.reason = False, "incomplete"
        result.detail = f"{len(result.episodes)} of {n} episodes finished"
    return result


def _watch(recv: Any, proc: Any, start: float, limits: EvalLimits, result: EvalResult, bar: tqdm) -> None:
    """Receive the child's messages until done, failure, death or a time limit."""
    ready, last = False, time.monotonic()
    while True:
        now = time.monotonic()
        total_left = start + limits.total_s - now
        step_left = last + (limits.episode_s if ready else limits.startup_s) - now
        if min(total_left, step_left) <= 0 or not recv.poll(min(total_left, step_left)):
            if total_left <= step_left:
                result.reason, result.detail = "total time limit", f"evaluation ran past {limits.total_s:g} s"
            elif not ready:
                result.reason, result.detail = (
                    "startup time limit",
                    f"env/agent not ready in {limits.startup_s:g} s",
                )
            else:
                result.reason = "episode time limit"
                result.detail = f"episode {len(result.episodes)} ran past {limits.episode_s:g} s"
            return
        try:
            msg = recv.recv()
        except EOFError:
            proc.join(5)
            result.reason = "crashed"
            result.detail = (
                f"evaluation process died (exit code {proc.exitcode}) after {len(result.episodes)} episodes"
            )
            return
        last = time.monotonic()
        if msg[0] == "ready":
            ready = True
        elif msg[0] == "episode":
            result.episodes.append(msg[2])
            if msg[3] is not None:
                result.trajectories.append(msg[3])
            bar.update(1)
        elif msg[0] == "refused":
            raise SubmissionRefused(msg[1])
        elif msg[0] == "fail":
            result.reason, result.detail = msg[1], msg[2]
            return
        elif msg[0] == "done":
            result.ok = True
            return
