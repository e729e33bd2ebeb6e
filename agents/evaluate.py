"""Greedy evaluation of any agent (``act(obs) -> LongTensor (N,)``, ``reset(done_mask)``) on test episodes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm import tqdm


@dataclass
class EvalResult:
    """Per-episode metrics (dicts of floats) and top-down trajectories of the evaluated episodes."""

    episodes: list[dict[str, float]] = field(default_factory=list)
    trajectories: list[dict[str, Any]] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        """Metrics averaged per episode, plus ``episodes`` (the count)."""
        keys = self.episodes[0].keys() if self.episodes else []
        out = {k: float(np.mean([e[k] for e in self.episodes])) for k in keys}
        out["episodes"] = float(len(self.episodes))
        return out


def with_pose(obs: dict[str, torch.Tensor], info: dict[str, Any]) -> dict[str, torch.Tensor]:
    """The observation plus the agent pose from ``info``, which the oracle reads: ``positions`` (of the episode
    the observation belongs to: ``next_positions`` after an auto-reset) and ``yaw``."""
    out = dict(obs)
    if "positions" in info:
        out["positions"] = info.get("next_positions", info["positions"])
    if "yaw" in info:
        out["yaw"] = info["yaw"]
    return out


def _goal_xy(env: Any, info: dict[str, Any], k: int) -> list[float] | None:
    """The final goal of the episode env ``k`` plays next (after a reset or an auto-reset)."""
    if "episode_index" not in info:
        return None
    return [float(v) for v in env.episodes[int(info["episode_index"][k])].goal_xy[:2]]


def evaluate(env: Any, agent: Any, n_episodes: int | None = None, seed: int = 0, progress: bool = True,
             desc: str = "eval") -> EvalResult:
    """Run ``agent`` on ``env`` until every env has finished ``ceil(n_episodes / num_envs)`` episodes.

    Each env contributes the same number of episodes, so short (often successful) episodes are not
    over-represented. ``n_episodes`` defaults to ``len(env.episodes)``.
    """
    n = env.num_envs
    n_episodes = int(n_episodes or len(env.episodes))
    quota = math.ceil(n_episodes / n)
    done_count = np.zeros(n, dtype=np.int64)
    result = EvalResult()
    obs, info = env.reset(seed=seed)
    agent.reset(None)
    paths: list[list[list[float]]] = [[] for _ in range(n)]
    goals = [_goal_xy(env, info, k) for k in range(n)]
    bar = tqdm(total=quota * n, desc=desc, unit="ep", disable=not progress, leave=False)
    while (done_count < quota).any():
        if "positions" in info:
            pose = info.get("next_positions", info["positions"])
            for k in range(n):
                paths[k].append(pose[k].tolist()[:2])
        actions = agent.act(with_pose(obs, info))
        obs, _, terminated, truncated, info = env.step(actions)
        done = (terminated.bool() | truncated.bool()).cpu()
        if "episode" in info:
            mask = info["done_mask"].bool().cpu()
            for k in torch.nonzero(mask).reshape(-1).tolist():
                paths[k].append(info["positions"][k].tolist()[:2])  # where the episode ended
                if done_count[k] < quota:
                    metrics = {m: float(v[k]) for m, v in info["episode"].items()}
                    result.episodes.append(metrics)
                    result.trajectories.append({"path": np.asarray(paths[k]), "goal": goals[k],
                                                "success": metrics.get("success", 0.0) > 0.5})
                    bar.update(1)
                done_count[k] += 1
                paths[k] = []
                goals[k] = _goal_xy(env, info, k)
        agent.reset(done)
    bar.close()
    return result
