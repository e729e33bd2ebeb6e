"""The one episode-playing loop: any agent (``act(obs) -> LongTensor (N,)``, ``reset(done_mask)``) on an env's
episodes, greedy, every episode of the first ``n`` exactly once.

``benchmark run`` calls it in process for custom scenes (``evaluate``), the leaderboard in its sandboxed child
process (``play_episodes`` with a per-episode time limit and a callback streaming each episode), so both report
the same per-episode results for the same agent and episodes. What the agent does wrong (raises, returns an
invalid or NaN action, runs past the time limit) raises ``AgentFault`` naming the reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import torch
from tqdm import tqdm

from tasks.actions import InvalidAction, check_actions

from .results import AgentFault, EvalResult, trace_of

__all__ = ["AgentFault", "EvalResult", "checked_action", "evaluate", "play_episodes", "with_pose"]


def with_pose(obs: dict[str, Any], info: dict[str, Any]) -> dict[str, Any]:
    """The observation plus the agent pose that the oracle reads: ``positions`` (N, 2) and ``yaw`` (N,) of the
    episode the observation belongs to (``next_positions`` / ``next_yaw`` after an auto-reset)."""
    out = dict(obs)
    for key in ("positions", "yaw"):
        if key in info:
            out[key] = info.get(f"next_{key}", info[key])
    return out


def checked_action(action: Any, num_envs: int, num_actions: int) -> torch.Tensor:
    """An agent's action as a long tensor (N,): ``tasks.actions.check_actions`` (the env's own check) on a torch
    tensor; anything else raises AgentFault naming what is wrong (NaN, count, type, range)."""
    if not isinstance(action, torch.Tensor):
        raise AgentFault("invalid action", f"act() returned {type(action).__name__}, expected a torch tensor")
    try:
        return check_actions(action, num_envs, num_actions)
    except InvalidAction as exc:
        raise AgentFault(exc.reason, f"act() returned {exc}") from exc


def _call(what: str, fn: Callable[..., Any], *args: Any) -> Any:
    try:
        return fn(*args)
    except Exception as exc:
        raise AgentFault(f"agent raised in {what}", trace_of(exc)) from exc


def _metrics(env: Any, info: dict[str, Any], k: int) -> dict[str, Any]:
    """Env ``k``'s finished episode: every metric as a float, ``episode_id``; non-finite metrics raise."""
    ep = {m: float(v[k]) for m, v in info["episode"].items()}
    bad = [m for m, v in ep.items() if not math.isfinite(v)]
    if bad:
        raise AgentFault("NaN metric", f"env reported non-finite {bad}")
    index = int(ep["episode_index"])
    ep["episode_id"] = str(getattr(env.episodes[index], "episode_id", index))
    return ep


def play_episodes(
    env: Any,
    agent: Any,
    n_episodes: int | None = None,
    seed: int = 0,
    keep_trajectories: int = 0,
    episode_s: float | None = None,
    on_episode: Callable[[int, dict, dict | None], None] | None = None,
    on_step: Callable[[], None] | None = None,
    progress: bool = False,
    desc: str = "eval",
    first: int = 0,
) -> EvalResult:
    """Play episodes ``first``..n-1 of ``env`` (file order: ``shuffle=False``), each exactly once, with every env
    of the batch; results come back in episode order. ``n_episodes`` defaults to ``len(env.episodes)``; ``first``
    > 0 resumes an evaluation whose earlier episodes are done (a deterministic agent's episode does not depend on
    which env of the batch plays it, or after which episode).

    ``keep_trajectories``: poses and actions of the first K episodes (enough to plot or film them).
    ``episode_s``: an episode taking more of this process's CPU time raises AgentFault("episode time limit");
    CPU time, not wall time, so other jobs loading the machine do not fail a slow agent. ``on_step()`` is called
    after every step of the batch (the evaluator's heartbeat, which catches an agent that blocks).
    ``on_episode(k, metrics, trajectory or None)`` is called for each counted episode in file order, as soon as it
    and every episode before it have finished (the leaderboard streams them; several envs finish out of order).
    """
    num = env.num_envs
    n = int(n_episodes or len(env.episodes))
    if n > len(env.episodes):
        raise ValueError(f"the env holds {len(env.episodes)} episodes, {n} were asked for")
    if not 0 <= first <= n:
        raise ValueError(f"first episode {first}: must be within 0..{n}")
    done: dict[int, tuple[dict, dict | None]] = {}
    obs, info = env.reset(seed=seed, first_episode=first) if first else env.reset(seed=seed)
    obs = with_pose(obs, info)
    _call("reset", agent.reset, torch.ones(num, dtype=torch.bool))
    traces = [_start_trace(obs, k) for k in range(num)]
    started = [time.process_time()] * num
    streamed = first  # the next episode to hand to on_episode (in file order)
    bar = tqdm(total=n, initial=first, desc=desc, unit="ep", disable=not progress, leave=False)
    while len(done) < n - first:
        with torch.no_grad():
            action = checked_action(_call("act", agent.act, obs), num, env.num_actions)
        obs, _reward, _term, _trunc, info = env.step(action)
        if on_step is not None:
            on_step()
        now = time.process_time()
        for k in range(num):
            traces[k]["actions"].append(int(action[k]))
            traces[k]["xy"].append(info["positions"][k].tolist()[:2])
            traces[k]["yaw"].append(float(info["yaw"][k]))
            if episode_s is not None and now - started[k] > episode_s:
                raise AgentFault("episode time limit", f"episode {len(done)} ran past {episode_s:g} s")
        obs = with_pose(obs, info)
        mask = info.get("done_mask")
        if "episode" not in info or mask is None:
            continue
        finished = torch.nonzero(mask.bool().cpu()).reshape(-1).tolist()
        for k in finished:
            ep = _metrics(env, info, k)
            index = int(ep["episode_index"])
            if first <= index < n and index not in done:  # one handed out again (the order wrapped) is not counted
                trace = traces[k] if index < keep_trajectories else None
                if trace is not None:
                    trace.update(
                        episode=index,
                        goal=[float(v) for v in env.episodes[index].goal_xy[:2]],
                        success=ep.get("success", 0.0) > 0.5,
                    )
                done[index] = (ep, trace)
                bar.update(1)
            traces[k] = _start_trace(obs, k)
            started[k] = now
        _call("reset", agent.reset, mask)
        while streamed < n and streamed in done:
            if on_episode is not None:
                on_episode(streamed, *done[streamed])
            streamed += 1
    bar.close()
    ordered = [done[i] for i in range(first, n)]
    return EvalResult([e for e, _ in ordered], [t for _, t in ordered if t is not None])


def _start_trace(obs: dict[str, Any], k: int) -> dict[str, Any]:
    """A new episode's trace: the start pose (from the pose ``with_pose`` put in the observation)."""
    xy = [obs["positions"][k].tolist()[:2]] if "positions" in obs else []
    return {"xy": xy, "yaw": [float(obs["yaw"][k])] if "yaw" in obs else [], "actions": []}


def evaluate(
    env: Any,
    agent: Any,
    n_episodes: int | None = None,
    seed: int = 0,
    progress: bool = True,
    desc: str = "eval",
    keep_trajectories: int = 24,
    journal: Any | None = None,
) -> EvalResult:
    """``play_episodes`` in this process, with a progress bar (``benchmark run`` on custom scenes, bench/).

    ``journal`` (a ``leaderboard.journal.EvalJournal``): the episodes an earlier, killed part of the same test
    finished are read back and play resumes from the next one; each new episode is appended as it finishes."""
    t0 = time.monotonic()
    n = int(n_episodes or len(env.episodes))
    before, kept = journal.load() if journal is not None else ([], [])
    first = min(len(before), n)
    on_episode = None if journal is None else (lambda k, ep, trace: journal.append(k, ep, trace, 0.0))
    if first < n:
        result = play_episodes(
            env, agent, n, seed, keep_trajectories, on_episode=on_episode, progress=progress, desc=desc, first=first
        )
    else:
        result = EvalResult()
    result.episodes = before[:first] + result.episodes
    result.trajectories = kept[: min(first, keep_trajectories)] + result.trajectories
    result.seconds = time.monotonic() - t0
    return result
