"""Training envs spread over several homes: one batched env per home, seen as one batch where env ``i`` plays in
home ``i mod H``.

Each home's env is a whole batched PointNav env (``tasks.lifecycle.NavBatchEnv``: its own navmap, goal fields,
goal provider, episode order and auto-reset), so a home steps exactly as it would alone; ``HomeMixEnv`` only
splits the actions by home and interleaves what comes back. ``info["home"]`` (N,) long says which home each env
plays in.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from .actions import check_actions
from .errors import TaskError


def envs_per_home(num_envs: int, homes: int) -> list[int]:
    """How many of ``num_envs`` envs play in each home when env ``i`` plays in home ``i mod homes``."""
    if homes < 1 or num_envs < homes:
        raise TaskError(f"{num_envs} envs cannot spread over {homes} homes (at least one env a home)")
    return [len(range(h, num_envs, homes)) for h in range(homes)]


class HomeMixEnv:
    """The batched envs of ``homes`` as one batch (env ``i`` of the batch = env ``i // H`` of home ``i mod H``);
    home ``h``'s env must hold ``envs_per_home(total, H)[h]`` envs."""

    def __init__(self, homes: Sequence[Any]) -> None:
        self.homes = list(homes)
        n_homes = len(self.homes)
        counts = [int(e.num_envs) for e in self.homes]
        self.num_envs = sum(counts)
        if counts != envs_per_home(self.num_envs, n_homes):
            raise TaskError(f"home envs of {counts} envs do not interleave (env i in home i mod {n_homes})")
        actions = {int(e.num_actions) for e in self.homes}
        if len(actions) != 1:
            raise TaskError(f"the homes' envs take different action counts {sorted(actions)}")
        self.num_actions = actions.pop()
        self.device = torch.device("cpu")
        env = torch.arange(self.num_envs)
        self.home = env % n_homes  # (N,) the home of each env
        offsets = torch.tensor([0, *counts]).cumsum(0)[:-1]
        self._order = offsets[self.home] + env // n_homes  # env i's row in the home-major concatenation
        self._slots = [torch.nonzero(self.home == h).reshape(-1) for h in range(n_homes)]

    @property
    def max_episode_steps(self) -> int:
        return int(self.homes[0].max_episode_steps)

    @max_episode_steps.setter
    def max_episode_steps(self, steps: int) -> None:
        for env in self.homes:
            env.max_episode_steps = steps

    def _mix(self, parts: list[Any]) -> Any:
        """One value per home (tensors, or dicts of them key by key) -> the batch's, in env order."""
        if isinstance(parts[0], dict):
            return {k: self._mix([p[k] for p in parts]) for k in parts[0]}
        return torch.cat([torch.as_tensor(p).cpu() for p in parts])[self._order]

    def _mix_info(self, infos: list[dict]) -> dict:
        """The homes' ``info`` dicts as one; ``episode`` (where some env ended) is zero in the homes where none did."""
        info = self._mix([{k: v for k, v in i.items() if k != "episode"} for i in infos])
        ended = [i["episode"] for i in infos if "episode" in i]
        if ended:
            zeros = {k: torch.zeros_like(v) for k, v in ended[0].items()}
            parts = [
                i.get("episode") or {k: z.new_zeros(e.num_envs) for k, z in zeros.items()}
                for i, e in zip(infos, self.homes, strict=True)
            ]
            info["episode"] = self._mix(parts)
        info["home"] = self.home.clone()
        return info

    def reset(self, seed: int | None = None) -> tuple[dict, dict]:
        """Reset every home's envs (``seed`` restarts each home's episode order)."""
        out = [env.reset(seed=seed) for env in self.homes]
        return self._mix([o for o, _ in out]), self._mix_info([i for _, i in out])

    def step(self, actions: Any) -> tuple[dict, torch.Tensor, torch.Tensor, torch.Tensor, dict]:
        """One step of every env: the actions go to each env's home, the results come back in env order."""
        actions = check_actions(actions, self.num_envs, self.num_actions, self.device)
        out = [env.step(actions[slot]) for env, slot in zip(self.homes, self._slots, strict=True)]
        obs, reward, terminated, truncated, infos = zip(*out, strict=True)
        return (
            self._mix(list(obs)),
            self._mix(list(reward)),
            self._mix(list(terminated)),
            self._mix(list(truncated)),
            self._mix_info(list(infos)),
        )

    def close(self) -> None:
        for env in self.homes:
            env.close()
