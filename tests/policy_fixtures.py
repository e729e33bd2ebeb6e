"""Small, real navigation-policy checkpoints (the layout NavRunner.save writes) for loader and leaderboard tests."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from agents.policy.config import DEFAULT_INPUTS, model_cfg, model_signature
from agents.policy.model import PaperRNNModel

SMALL_NETWORK = {"trunk_dims": [16, 8], "rnn_hidden_dim": 8, "head_dims": [8]}


def policy_checkpoint(
    path: Path, obs_dim: int = 12, nan_weights: bool = False, edit: Any = None, network: dict | None = None
) -> Path:
    """Save a freshly initialised PaperRNNModel actor with its config; ``edit(infos)`` may tamper with the config."""
    actor_cfg = model_cfg(network or SMALL_NETWORK, 3, inputs=DEFAULT_INPUTS)
    kwargs = {k: v for k, v in actor_cfg.items() if k != "class_name"}
    obs = TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1])
    actor = PaperRNNModel(obs, {"actor": ["policy"]}, "actor", 1, **kwargs)
    state = actor.state_dict()
    if nan_weights:
        state = {k: torch.full_like(v, float("nan")) if v.is_floating_point() else v for k, v in state.items()}
    infos = {
        "signature": model_signature({"actor": actor_cfg}, obs_dim),
        "actor_cfg": copy.deepcopy(actor_cfg),
        "meta": {"preset": "test"},
        "train_state": {},
        "env_cfg": {"goal_encoding": "cos_sin"},
    }
    if edit is not None:
        edit(infos)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"actor_state_dict": state, "iter": 0, "infos": infos}, path)
    return path
