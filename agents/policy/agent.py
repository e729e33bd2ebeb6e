"""The trained policy as an agent: ``act(obs) -> LongTensor (N,)`` (greedy), ``reset(done_mask)``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from .errors import CheckpointMismatch
from .model import PaperRNNModel
from .runner import read_policy_checkpoint
from .schema import actor_kwargs, checked_infos
from .vecenv import DEFAULT_GOAL_ENCODING, encode_observation


def actor_from_checkpoint(path: str | Path) -> tuple[PaperRNNModel, dict]:
    """Rebuild the actor of a NavRunner checkpoint (weights only, no code unpickled); returns (actor, infos).

    The config is checked against ``agents.policy.schema`` first: class names come from this package, never
    from the file.
    """
    data = read_policy_checkpoint(Path(path))
    infos = checked_infos(data.get("infos"), str(path))
    obs = TensorDict({"policy": torch.zeros(1, int(infos["signature"]["obs_dim"]))}, batch_size=[1])
    try:
        actor = PaperRNNModel(obs, {"actor": ["policy"]}, "actor", 1, **actor_kwargs(infos))
    except ValueError as exc:
        raise CheckpointMismatch(f"checkpoint {path}: its actor config does not build: {exc}") from exc
    try:
        actor.load_state_dict(data["actor_state_dict"])
    except RuntimeError as exc:
        raise CheckpointMismatch(f"checkpoint {path}: actor weights do not fit its config: {exc}") from exc
    return actor, infos


class PolicyAgent:
    """Greedy PPO-LSTM agent over frozen VAE latents."""

    def __init__(self, actor: PaperRNNModel, encoder: Any, goal_encoding: str = DEFAULT_GOAL_ENCODING) -> None:
        self.actor = actor.eval()
        self.encoder = encoder
        self.goal_encoding = goal_encoding
        self.actor.reset()

    @classmethod
    def from_checkpoint(cls, path: str | Path, encoder: Any) -> PolicyAgent:
        actor, infos = actor_from_checkpoint(path)
        return cls(actor, encoder, (infos.get("env_cfg") or {}).get("goal_encoding", "polar"))

    @torch.no_grad()
    def act(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Most probable action per env, (N,) long; a float NaN tensor when the network's output is not finite
        (the evaluator records that as a failure: an agent that emits NaN is never ranked)."""
        action = self.actor(encode_observation(self.encoder, obs, self.goal_encoding)).reshape(-1)
        return action if bool(torch.isnan(action).any()) else action.long()

    def reset(self, done_mask: torch.Tensor | None = None) -> None:
        """Zero the LSTM state of finished envs (all envs when ``done_mask`` is None)."""
        if done_mask is None:
            self.actor.reset()
        else:
            self.actor.reset(done_mask.bool().cpu().long())
