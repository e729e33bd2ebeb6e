"""The paper's recurrent actor-critic as an rsl-rl model: FC512-tanh, FC256-tanh, LSTM256, head FC256-tanh.

rsl-rl's ``RNNModel`` feeds observations straight into the LSTM; the paper puts two tanh layers before it.
``PaperRNNModel`` adds that trunk and keeps everything else (hidden-state handling, recurrent mini-batches,
normalisation, distribution) as rsl-rl does it. rsl-rl builds actor and critic as two models, so each has its own
trunk (the paper shares one; the rollout and update semantics are otherwise the same).
"""

from __future__ import annotations

import copy

import torch
import torch.nn as nn
from rsl_rl.models import RNNModel
from rsl_rl.models.mlp_model import MLPModel
from rsl_rl.models.rnn_model import _TorchLSTMModel
from rsl_rl.modules import MLP, RNN, HiddenState
from tensordict import TensorDict


class PaperRNNModel(RNNModel):
    """obs -> MLP(trunk_dims, tanh) -> LSTM(rnn_hidden_dim) -> MLP(hidden_dims, tanh) -> output (or distribution)."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (256,),
        activation: str = "tanh",
        obs_normalization: bool = False,
        distribution_cfg: dict | None = None,
        rnn_type: str = "lstm",
        rnn_hidden_dim: int = 256,
        rnn_num_layers: int = 1,
        trunk_dims: tuple[int, ...] | list[int] = (512, 256),
    ) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization,
                         distribution_cfg, rnn_type, rnn_hidden_dim, rnn_num_layers)
        trunk_dims = list(trunk_dims)
        self.trunk = MLP(self.obs_dim, trunk_dims[-1], trunk_dims[:-1], activation, last_activation=activation)
        self.rnn = RNN(trunk_dims[-1], rnn_hidden_dim, rnn_num_layers, rnn_type)

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        """Concatenate and normalise the observation groups, apply the trunk, then the LSTM."""
        latent = MLPModel.get_latent(self, obs)
        latent = self.trunk(latent)
        return self.rnn(latent, masks, hidden_state).squeeze(0)

    def as_jit(self) -> nn.Module:
        if not isinstance(self.rnn.rnn, nn.LSTM):
            raise NotImplementedError("TorchScript export of PaperRNNModel supports rnn_type 'lstm' only")
        return _TorchPaperLSTM(self)

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        raise NotImplementedError("ONNX export of PaperRNNModel is not supported; use as_jit() or the checkpoint")


class _TorchPaperLSTM(_TorchLSTMModel):
    """TorchScript copy of a PaperRNNModel: rsl-rl's LSTM export with the trunk in front."""

    def __init__(self, model: PaperRNNModel) -> None:
        super().__init__(model)
        self.trunk = copy.deepcopy(model.trunk)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.trunk(self.obs_normalizer(x))
        x, (h, c) = self.rnn(x.unsqueeze(0), (self.hidden_state, self.cell_state))
        self.hidden_state[:] = h
        self.cell_state[:] = c
        return self.deterministic_output(self.mlp(x.squeeze(0)))
