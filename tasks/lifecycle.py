"""The episode lifecycle every batched PointNav env shares: episode choice, termination, truncation, auto-reset
and the ``info`` dict.

``tasks.vector.PointNavVecEnv`` (SAPIEN cameras) and ``agents.policy.cached_env.CachedPointNavEnv`` (latent
cache) subclass ``NavBatchEnv``: they move their agents (a ``tasks.nav_core.NavCore`` each, or one per
sub-env), start the episodes they are told to and supply observations. When an episode ends, which one starts
next and what ``info`` reports is decided here, once, for both.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import torch

from astarnav_core.metric_spec import core_metric_names

from .episode_order import EpisodeOrder
from .metric_plugins import plugin_metric_names
from .nav_core import NavCore

MAX_EPISODE_STEPS = 500
METRIC_KEYS = core_metric_names()  # the declared built-ins (astarnav_core.metric_spec) NavCore computes
AGENT_FIELDS = {"positions": "pos", "yaw": "yaw", "goal_index": "goal_idx", "episode_index": "episode_idx"}
Step = tuple[dict, torch.Tensor, torch.Tensor, torch.Tensor, dict]


class NavBatchEnv(ABC):
    """``num_envs`` PointNav agents stepped as one batch, with auto-reset and ``info["episode"]``.

    A subclass sets ``num_envs``, ``num_actions`` and ``device``, calls ``_init_lifecycle`` and supplies the
    hooks below. ``max_episode_steps`` may be changed at any time (tests shorten episodes).
    """

    num_envs: int
    num_actions: int
    device: torch.device
    max_episode_steps: int = MAX_EPISODE_STEPS

    def _init_lifecycle(self, episodes: int, shuffle: bool, seed: int) -> None:
        self.order = EpisodeOrder(episodes, shuffle, seed)
        self.seed = int(seed)
        self.steps = torch.zeros(self.num_envs, device=self.device)  # steps of each env's current episode

    # ---------------------------------------------------------------- what a subclass supplies
    @abstractmethod
    def _advance(self, actions: Any) -> tuple[torch.Tensor, torch.Tensor]:
        """Check ``actions`` and move every agent one step: (reward (N,) float, terminated (N,) bool)."""

    @abstractmethod
    def _start(self, envs: list[int], episodes: list[int], seed: int | None) -> None:
        """Start episode ``episodes[k]`` in env ``envs[k]``; ``seed`` is given for a reset of every env."""

    @abstractmethod
    def _cores(self) -> list[NavCore]:
        """The agents' state: one ``NavCore``, or one per sub-env in batch order."""

    @abstractmethod
    def _metrics(self) -> dict[str, torch.Tensor]:
        """The metrics after this step (``tasks.nav_core.NavCore.evaluation``), asked only when an episode ends."""

    def _agents(self) -> dict[str, torch.Tensor]:
        """Copies of every agent's positions (N, 2), yaw (N,), goal and episode index (N,)."""
        cores = self._cores()
        return {key: torch.cat([getattr(c, name) for c in cores]).clone() for key, name in AGENT_FIELDS.items()}

    @abstractmethod
    def observe(self) -> dict[str, torch.Tensor]:
        """The observation of every agent now."""

    # ---------------------------------------------------------------- the lifecycle
    def reset(self, seed: int | None = None, first_episode: int = 0) -> tuple[dict, dict]:
        """Start a new episode in every env; ``seed`` restarts the episode order (in file order at
        ``first_episode``)."""
        if seed is not None:
            self.seed = int(seed)
            self.order.restart(self.seed, first_episode)
        self._begin(list(range(self.num_envs)), self.seed)
        agents = self._agents()
        return self.observe(), {k: agents[k] for k in ("positions", "yaw", "episode_index")}

    def step(self, actions: Any) -> Step:
        """One step of every agent; finished envs report ``info["episode"]`` and start their next episode."""
        reward, terminated = self._advance(actions)
        self.steps += 1
        truncated = (self.steps >= self.max_episode_steps) & ~terminated
        done = terminated | truncated
        agents = self._agents()
        info: dict[str, Any] = {
            "positions": agents["positions"],
            "yaw": agents["yaw"],
            "done_mask": done,
            "goal_index": agents["goal_index"],
        }
        if bool(done.any()):  # the habitat-lab metrics only when some episode ended
            metrics = self._metrics()
            info["episode"] = {k: metrics[k].float() for k in (*METRIC_KEYS, *plugin_metric_names())}
            info["episode"].update(steps=self.steps.clone(), episode_index=metrics["episode_index"].float())
            self._begin(torch.nonzero(done).reshape(-1).tolist(), None)
            agents = self._agents()
        info["next_positions"] = agents["positions"]
        info["next_yaw"] = agents["yaw"]
        info["episode_index"] = agents["episode_index"]
        return self.observe(), reward, terminated, truncated, info

    def _begin(self, envs: list[int], seed: int | None) -> None:
        """Draw the next episodes for ``envs`` and start them."""
        self._start(envs, self.order.next(len(envs)), seed)
        self.steps[envs] = 0.0
