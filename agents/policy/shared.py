"""The paper's shared network in rsl-rl: one FC512-FC256-LSTM256 trunk, a policy head and a value head on it.

rsl-rl's PPO holds an ``actor`` and a ``critic`` model and calls them one after the other on the same
observations (``act``: actor then critic; ``update``: actor then critic on the same mini-batch). Here the actor
is the paper's recurrent model and the critic (``ValueHead``) is only a head that reads the actor's trunk output:
when it is called on the very observations the actor has just processed it reuses that output (one trunk and
LSTM pass per step, and both losses train the shared trunk, as in the paper); otherwise (``compute_returns``'
bootstrap value) it runs the actor's trunk itself. Its hidden state is the actor's. ``SharedTrunkPPO`` binds
the two; the optimizer sees each parameter once (the head does not register the actor as a submodule).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn as nn
from rsl_rl.modules import MLP, HiddenState
from tensordict import TensorDict

from .model import PaperRNNModel
from .ppo import GuardedPPO


def _same_state(a: HiddenState, b: HiddenState) -> bool:
    """Whether two hidden states are the same values (rsl-rl stores the actor's and the critic's copies apart)."""
    if a is b:
        return True
    if isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b):
        return all(x is y or (x.shape == y.shape and torch.equal(x, y)) for x, y in zip(a, b, strict=True))
    return False


class SharedTrunkActor(PaperRNNModel):
    """``PaperRNNModel`` that remembers the trunk output of its last call, for the value head to reuse."""

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        latent = super().get_latent(obs, masks, hidden_state)
        self._last = (obs, masks, hidden_state, latent)
        return latent

    def shared_latent(self, obs: TensorDict, masks: torch.Tensor | None, hidden_state: HiddenState) -> torch.Tensor:
        """The trunk output for these inputs: the last call's when they are the same objects, else a new pass."""
        last = getattr(self, "_last", None)
        self._last = None  # reused once at most
        if last is not None and last[0] is obs and last[1] is masks and _same_state(last[2], hidden_state):
            return last[3]
        return super().get_latent(obs, masks, hidden_state)


class ValueHead(nn.Module):
    """The critic: FC256-tanh (``hidden_dims``) -> value, on a ``SharedTrunkActor``'s trunk output.

    rsl-rl builds every model as ``cls(obs, obs_groups, obs_set, output_dim, **cfg)`` with the same config keys
    for actor and critic, hence ``PaperRNNModel``'s signature; the head reads only the last four it names."""

    is_recurrent: bool = True

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (256,),
        activation: str = "tanh",
        rnn_hidden_dim: int = 256,
        **_trunk_cfg: Any,
    ) -> None:
        super().__init__()
        self.mlp = MLP(int(rnn_hidden_dim), output_dim, list(hidden_dims), activation)
        self._actor: list[SharedTrunkActor] = []  # a list: not a submodule, so its parameters are not ours

    def bind(self, actor: SharedTrunkActor) -> None:
        if not isinstance(actor, SharedTrunkActor):
            raise TypeError(f"ValueHead needs a SharedTrunkActor, got {type(actor).__name__}")
        self._actor[:] = [actor]

    @property
    def actor(self) -> SharedTrunkActor:
        if not self._actor:
            raise RuntimeError("ValueHead is not bound to an actor (use SharedTrunkPPO)")
        return self._actor[0]

    def forward(
        self,
        obs: TensorDict,
        masks: torch.Tensor | None = None,
        hidden_state: HiddenState = None,
        stochastic_output: bool = False,
    ) -> torch.Tensor:
        return self.mlp(self.actor.shared_latent(obs, masks, hidden_state))

    def reset(self, dones: torch.Tensor | None = None, hidden_state: HiddenState = None) -> None:
        self.actor.reset(dones, hidden_state)

    def get_hidden_state(self) -> HiddenState:
        return self.actor.get_hidden_state()

    def detach_hidden_state(self, dones: torch.Tensor | None = None) -> None:
        self.actor.detach_hidden_state(dones)

    def update_normalization(self, obs: TensorDict) -> None:
        """The actor's normaliser is the trunk's: nothing of the head's own."""


class SharedTrunkPPO(GuardedPPO):
    """rsl-rl PPO (with the divergence guard) and the critic bound to the actor's trunk (see the module
    docstring)."""

    def __init__(self, actor: SharedTrunkActor, critic: ValueHead, storage: Any, **kwargs: Any) -> None:
        critic.bind(actor)
        super().__init__(actor, critic, storage, **kwargs)
