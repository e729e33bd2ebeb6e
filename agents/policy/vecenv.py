"""rsl-rl VecEnv over a batched PointNav env: frozen-VAE latents in, curriculum driven by finished episodes.

Policy observation group ``policy`` = concat(z_rgb, z_depth, goal, heading), goal = (rho, cos phi, sin phi) by
default (as Habitat's PointNav baselines feed it; ``goal_encoding="polar"`` gives the env's raw (rho, phi), which
PPO failed to learn from at small step budgets: see docs/measurements.md). Actions arrive from rsl-rl
as float indices (N, 1) and go to the env's action check unchanged. Finished training episodes are reported to
the curriculum (``episode_done``), their success/SPL go to ``extras["log"]`` (TensorBoard through rsl-rl's
logger) and to ``history`` (the training curve).

In a distributed job (``enable_sync``, which ``NavRunner`` calls on every rank) finished episodes are held until
``sync_episodes`` (once an iteration, after the update): it gathers every rank's episodes of the iteration and
replays them, rank 0's first, into the curriculum, the counters and the history of every rank, so each rank holds
the same global episode count and curriculum stage. One process keeps counting each episode as it finishes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

EMA_ALPHA = 0.05
# How the pointgoal (rho, phi) reaches the policy: "polar" as the env gives it, "cos_sin" as (rho, cos phi, sin phi)
# (phi wraps at +-pi, so a goal just behind the agent flips between two extreme raw values).
GOAL_ENCODINGS = {"polar": 2, "cos_sin": 3}
DEFAULT_GOAL_ENCODING = "cos_sin"


def goal_dims(goal_encoding: str = DEFAULT_GOAL_ENCODING) -> int:
    """Size of the trailing goal block (pointgoal + heading) of the ``policy`` observation."""
    if goal_encoding not in GOAL_ENCODINGS:
        raise ValueError(f"unknown goal encoding {goal_encoding!r}; choose from {', '.join(GOAL_ENCODINGS)}")
    return GOAL_ENCODINGS[goal_encoding] + 1


@torch.no_grad()
def encode_observation(
    encoder: Any, obs: dict[str, torch.Tensor], goal_encoding: str = DEFAULT_GOAL_ENCODING
) -> TensorDict:
    """PointNav observations -> TensorDict ``policy`` = concat(z_rgb, z_depth, pointgoal, heading).

    The latents come from the frames (``rgb``, ``depth``) or, on the cached path, from ``posterior`` (N, 4, Nz).
    """
    n = obs["pointgoal"].shape[0]
    goal_dims(goal_encoding)
    if "posterior" in obs:  # a latent cache gave (mu, logvar) for the pose: no picture to encode
        z_rgb, z_depth = encoder.from_posterior(obs["posterior"])
    else:
        z_rgb, z_depth = encoder.encode(obs["rgb"], obs["depth"])
    pointgoal = obs["pointgoal"].float().cpu().reshape(n, -1)
    if goal_encoding == "cos_sin":
        pointgoal = torch.stack([pointgoal[:, 0], pointgoal[:, 1].cos(), pointgoal[:, 1].sin()], dim=-1)
    heading = obs["heading"].float().cpu().reshape(n, -1)
    policy = torch.cat([z_rgb.float().cpu(), z_depth.float().cpu(), pointgoal, heading], dim=-1)
    return TensorDict({"policy": policy}, batch_size=[n])


def stage_number(curriculum: Any) -> float:
    """The curriculum's current stage as a number (0 when there is no curriculum)."""
    if curriculum is None or not hasattr(curriculum, "stage_info"):
        return 0.0
    return float(curriculum.stage_info().get("stage", 0))


class NavVecEnv(VecEnv):
    """Adapter: ``env`` is a ``tasks.make_env`` env, ``encoder`` a frozen ``TwinEncoder``."""

    def __init__(
        self,
        env: Any,
        encoder: Any,
        curriculum: Any = None,
        max_episode_length: int = 500,
        on_step: Callable[[NavVecEnv], None] | None = None,
        seed: int | None = 0,
        goal_encoding: str = DEFAULT_GOAL_ENCODING,
        clock_start: float | None = None,
    ) -> None:
        goal_dims(goal_encoding)
        # the run's wall clock: started at ``clock_start`` (time.time(), default now), plus what a resumed
        # checkpoint had spent before (``wall_seconds``)
        self.clock_start = time.time() if clock_start is None else float(clock_start)
        self.seconds_before = 0.0
        self.goal_encoding = goal_encoding
        self.env = env
        self.encoder = encoder
        self.curriculum = curriculum
        self.on_step = on_step
        self.num_envs = int(env.num_envs)
        # rsl-rl's VecEnv.num_actions is the width of the action tensor: one float column holding the index (see
        # CategoricalDistribution); the env's num_actions (3, or 4 with STOP) is this adapter's num_categories
        self.num_actions = 1
        self.num_categories = int(env.num_actions)
        self.max_episode_length = max_episode_length
        self.device = "cpu"
        self.cfg = {"num_envs": self.num_envs, "num_categories": self.num_categories, "goal_encoding": goal_encoding}
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.total_steps = 0
        self.total_episodes = 0
        self.success_ema: float | None = None
        self.spl_ema: float | None = None
        self.history: list[dict[str, float]] = []
        self.world_size = 1  # processes training together (enable_sync)
        self.local_episodes = 0  # episodes this process finished (= total_episodes in one process)
        self.home_episodes: list[int] = []  # finished episodes per home (a multi-home env's ``info["home"]``)
        self._pending: list[tuple[float, float, int | None]] = []
        self._steps_since_sync = 0
        obs, self.last_info = env.reset(seed=seed)
        self._obs = self.encode(obs)

    # -- observations ---------------------------------------------------------------------------------------------
    def encode(self, obs: dict[str, torch.Tensor]) -> TensorDict:
        """Raw env observations -> TensorDict with the ``policy`` group."""
        return encode_observation(self.encoder, obs, self.goal_encoding)

    def get_observations(self) -> TensorDict:
        return self._obs

    # -- stepping -------------------------------------------------------------------------------------------------
    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        # rsl-rl's float action column goes to the env as it is: the env's check (tasks.actions) refuses a
        # non-integer or out-of-range index instead of this adapter rounding or clamping it
        obs, reward, terminated, truncated, info = self.env.step(actions.reshape(self.num_envs, -1)[:, 0])
        self.last_info = info
        self._obs = self.encode(obs)
        terminated, truncated = terminated.bool().cpu(), truncated.bool().cpu()
        dones = terminated | truncated
        self.episode_length_buf += 1
        self.episode_length_buf[dones] = 0
        if self.world_size > 1:
            self._steps_since_sync += self.num_envs
        else:
            self.total_steps += self.num_envs
        extras: dict[str, Any] = {"time_outs": (truncated & ~terminated).float()}
        if "episode" in info:
            extras["log"] = self._finish_episodes(info)
        if self.on_step is not None:
            self.on_step(self)
        return self._obs, reward.float().cpu().reshape(-1), dones.long(), extras

    def _finish_episodes(self, info: dict) -> dict[str, torch.Tensor]:
        mask = info["done_mask"].bool().cpu()
        ep = {k: v.float().cpu()[mask] for k, v in info["episode"].items()}
        homes = info["home"].cpu()[mask].tolist() if "home" in info else [None] * int(mask.sum())
        for s, spl, home in zip(ep["success"].tolist(), ep["spl"].tolist(), homes, strict=True):
            self.local_episodes += 1
            if self.world_size > 1:
                self._pending.append((s, spl, home))
            else:
                self._count_episode(s, spl, home)
        log = {f"Episode/{k}": v for k, v in ep.items()}
        log["Curriculum/stage"] = torch.tensor(stage_number(self.curriculum))
        return log

    def _count_episode(self, s: float, spl: float, home: int | None = None) -> None:
        """One finished episode (of any rank; in home ``home`` of a multi-home env) into the curriculum, the
        counters, the EMAs and the history."""
        if self.curriculum is not None:
            self.curriculum.episode_done(bool(s > 0.5))
        self.total_episodes += 1
        if home is not None:
            self.home_episodes += [0] * (home + 1 - len(self.home_episodes))
            self.home_episodes[home] += 1
        self.success_ema = s if self.success_ema is None else (1 - EMA_ALPHA) * self.success_ema + EMA_ALPHA * s
        self.spl_ema = spl if self.spl_ema is None else (1 - EMA_ALPHA) * self.spl_ema + EMA_ALPHA * spl
        self.history.append(
            {"episode": float(self.total_episodes), "success": s, "spl": spl, "stage": stage_number(self.curriculum)}
        )

    # -- distributed training -------------------------------------------------------------------------------------
    def enable_sync(self, world_size: int) -> None:
        """Hold finished episodes for ``sync_episodes`` (a job of ``world_size`` > 1 processes)."""
        self.world_size = int(world_size)

    def sync_episodes(self) -> int:
        """Gather the episodes every rank finished since the last call and count them on every rank, in rank order
        (a collective: every rank calls it once an iteration); returns how many there were."""
        from .distributed import gather

        if self.world_size <= 1:
            return 0
        per_rank = gather((self._pending, self._steps_since_sync))
        self._pending, self._steps_since_sync = [], 0
        self.total_steps += sum(steps for _, steps in per_rank)
        episodes = [ep for pending, _ in per_rank for ep in pending]
        for s, spl, home in episodes:
            self._count_episode(s, spl, home)
        return len(episodes)

    # -- training state (saved in runner checkpoints) -------------------------------------------------------------
    def training_state(self) -> dict[str, Any]:
        """Counters, EMAs, curve history and the curriculum state, as plain checkpointable types."""
        return {
            "total_steps": self.total_steps,
            "total_episodes": self.total_episodes,
            "success_ema": self.success_ema,
            "spl_ema": self.spl_ema,
            "history": {k: [h[k] for h in self.history] for k in ("episode", "success", "spl", "stage")},
            "curriculum": self.curriculum.state_dict() if self.curriculum is not None else None,
            "wall_seconds": self.wall_seconds(),
        } | ({"home_episodes": list(self.home_episodes)} if self.home_episodes else {})

    def wall_seconds(self) -> float:
        """Wall time spent on the steps this env holds: this process's since ``clock_start`` and, after a resume,
        the checkpoint's (the work after a run's last checkpoint is lost with it, so is its time)."""
        return self.seconds_before + time.time() - self.clock_start

    def load_training_state(self, state: dict[str, Any]) -> None:
        """Restore what ``training_state`` saved (a resumed run continues counters and curriculum stage)."""
        self.total_steps = int(state.get("total_steps", 0))
        self.total_episodes = int(state.get("total_episodes", 0))
        self.success_ema, self.spl_ema = state.get("success_ema"), state.get("spl_ema")
        self.seconds_before = float(state.get("wall_seconds", 0.0))  # 0 for checkpoints that predate it
        self.home_episodes = [int(n) for n in state.get("home_episodes", [])]
        hist = state.get("history") or {}
        keys = ("episode", "success", "spl", "stage")
        self.history = [dict(zip(keys, row, strict=True)) for row in zip(*(hist.get(k, []) for k in keys), strict=True)]
        if self.curriculum is not None and state.get("curriculum") is not None:
            self.curriculum.load_state_dict(state["curriculum"])

    def close(self) -> None:
        if hasattr(self.env, "close"):
            self.env.close()
