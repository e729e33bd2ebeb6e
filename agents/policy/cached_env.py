"""Training env on a latent cache: the tasks' batched PointNav step with observations read from the cache.

No SAPIEN: ``num_envs`` agents are one ``tasks.nav_core.NavCore`` (the step the rendered env runs), and each
step's visual observation is the VAE posterior of the agent's pose, interpolated from an
``agents.perception.LatentCache``. The interface is ``tasks.make_env``'s (reset, step with auto-reset,
``info["episode"]`` on finished envs), with ``obs["posterior"]`` (N, 4, Nz) in place of ``rgb`` and ``depth``,
so ``NavVecEnv`` trains on it unchanged. Start yaws snap to the cache's 10 deg headings, where the 10 deg turns
keep them, so the heading lookup is exact; evaluation renders for real. ``device`` (default the CPU) holds the
agents' state and the latent table (``scripts/gpu_check.sh`` runs it on CUDA); what ``NavVecEnv`` hands rsl-rl
stays on the CPU.
"""

from __future__ import annotations

import math
from typing import Any

import torch

from agents.perception.latent_cache import LatentCache
from scene_import import SceneBundle
from tasks import Episode, GoalProvider
from tasks.actions import check_actions
from tasks.errors import TaskError
from tasks.goals import FinalGoalProvider
from tasks.lifecycle import NavBatchEnv
from tasks.nav_core import NavCore

FIELD_CAPACITY = 4096  # final-goal distance fields kept: every training goal, after the first visits
WAYPOINT_BYTES = 2**30  # waypoint windows kept: most of a curriculum stage's (quantico-0: ~1.3 GB at WP-10)


class CachedPointNavEnv(NavBatchEnv):
    """``num_envs`` PointNav agents in ``bundle`` stepped in one batch, observing through ``cache``; the episode
    lifecycle is ``tasks.lifecycle.NavBatchEnv``'s, the same as the rendered env's."""

    def __init__(
        self,
        bundle: SceneBundle,
        episodes: list[Episode],
        cache: LatentCache,
        num_envs: int,
        goal_provider: GoalProvider | None = None,
        stop_action: bool = False,
        seed: int = 0,
        shuffle: bool = True,
        snap_yaw: bool = True,
        device: torch.device | str = "cpu",
        field_capacity: int = FIELD_CAPACITY,
        waypoint_bytes: int = WAYPOINT_BYTES,
    ) -> None:
        if num_envs < 1:
            raise TaskError(f"num_envs must be >= 1, got {num_envs}")
        if not episodes:
            raise TaskError("the cached env needs at least one episode")
        self.bundle = bundle
        self.navmap = bundle.navmap
        self.episodes = episodes
        self.device = torch.device(device)
        self.cache = cache.to(self.device)
        self.num_envs = int(num_envs)
        self.stop_action = bool(stop_action)
        self.num_actions = 4 if stop_action else 3
        self.goal_provider = goal_provider or FinalGoalProvider()
        self.core = NavCore(self.navmap, self.num_envs, self.device, stop_action, field_capacity, waypoint_bytes)
        self.snap_yaw = snap_yaw
        self._yaw_step = 2 * math.pi / cache.lattice.spec.headings
        self._init_lifecycle(len(episodes), shuffle, seed)

    def _advance(self, actions: Any) -> tuple[torch.Tensor, torch.Tensor]:
        reward = self.core.step(check_actions(actions, self.num_envs, self.num_actions, self.device)).clone()
        return reward, self.core.terminated()

    def _start(self, envs: list[int], episodes: list[int], seed: int | None) -> None:
        eps = [self.episodes[k] for k in episodes]
        yaws = [round(ep.start_yaw / self._yaw_step) * self._yaw_step if self.snap_yaw else ep.start_yaw for ep in eps]
        self.core.begin(envs, eps, episodes, self.goal_provider, yaws=yaws)

    def _cores(self) -> list[NavCore]:
        return [self.core]

    def _metrics(self) -> dict[str, torch.Tensor]:
        return self.core.evaluation()

    def observe(self) -> dict[str, torch.Tensor]:
        pointgoal, heading = self.core.pointgoal_heading()
        return {
            "posterior": self.cache.lookup(self.core.pos, self.core.yaw),
            "pointgoal": pointgoal,
            "heading": heading,
        }

    def close(self) -> None:
        """Nothing to release (no renderer)."""
