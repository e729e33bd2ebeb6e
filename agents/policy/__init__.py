"""The navigation policy: PPO with the paper's LSTM actor-critic on rsl-rl, over frozen VAE latents.

Public face::

    from agents.policy import NavVecEnv, NavRunner, PolicyAgent, train_cfg, CategoricalDistribution
    vec = NavVecEnv(tasks_env, encoder, curriculum)
    runner = NavRunner(vec, train_cfg(num_categories=3, num_steps_per_env=64), run_dir)
    runner.learn(100)
    agent = PolicyAgent(runner.alg.get_policy(), encoder)   # act(obs) -> LongTensor (N,), reset(done_mask)
"""

from .agent import PolicyAgent, actor_from_checkpoint
from .config import PAPER_NETWORK, PAPER_PPO, train_cfg
from .distribution import CategoricalDistribution
from .errors import CheckpointMismatch, PolicyError, TrainingDiverged
from .model import PaperRNNModel
from .runner import NavRunner, latest_checkpoint, read_policy_checkpoint
from .vecenv import NavVecEnv, encode_observation

__all__ = [
    "PAPER_NETWORK",
    "PAPER_PPO",
    "CategoricalDistribution",
    "CheckpointMismatch",
    "NavRunner",
    "NavVecEnv",
    "PaperRNNModel",
    "PolicyAgent",
    "PolicyError",
    "TrainingDiverged",
    "actor_from_checkpoint",
    "encode_observation",
    "latest_checkpoint",
    "read_policy_checkpoint",
    "train_cfg",
]
