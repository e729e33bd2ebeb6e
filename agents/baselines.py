"""Baseline agents with the policy's interface ``act(obs) -> LongTensor (N,)``, ``reset(done_mask)``.

- ``RandomAgent``: uniform random actions (the lower bound).
- ``OracleAgent``: follows the A* path (pyastar2d on the navmap) to the current goal (the upper bound, SPL ~1).
  It reads the agent pose from ``obs["positions"]`` (N, 2) and ``obs["yaw"]`` (N,), which the evaluation loop
  copies from the env's ``info``; the goal comes from ``pointgoal`` (rho, phi in the agent frame, phi to the left).
"""

from __future__ import annotations

import math

import numpy as np
import pyastar2d
import torch
from scipy import ndimage

from scene_import.navmap import NavMap

MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2
TURN_STEP = math.radians(10.0)


class RandomAgent:
    """Uniformly random actions over ``num_actions``, seeded."""

    def __init__(self, num_actions: int = 3, seed: int = 0) -> None:
        self.num_actions = num_actions
        self.generator = torch.Generator().manual_seed(seed)

    def act(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        n = obs["pointgoal"].shape[0]
        return torch.randint(0, self.num_actions, (n,), generator=self.generator)

    def reset(self, done_mask: torch.Tensor | None = None) -> None:
        """Stateless."""


def _wrap(angle: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


class OracleAgent:
    """Turn towards a look-ahead point on the A* path, move forward when facing it within half a turn step."""

    def __init__(self, navmap: NavMap, lookahead_m: float = 0.4, replan_m: float = 0.3,
                 clearance_m: float = 0.3) -> None:
        self.navmap = navmap
        self.lookahead_m = lookahead_m
        self.replan_m = replan_m
        # cells near obstacles cost more, so the path keeps off walls and look-ahead lines do not cut corners
        clearance = ndimage.distance_transform_edt(navmap.free) * navmap.resolution
        penalty = 1.0 + 20.0 * np.clip(1.0 - clearance / clearance_m, 0.0, 1.0)
        self.weights = np.where(navmap.free, penalty, np.inf).astype(np.float32)
        # nearest free cell of every cell, to snap poses that sit on an eroded border
        _, self._nearest = ndimage.distance_transform_edt(~navmap.free, return_indices=True)
        self._paths: dict[int, np.ndarray] = {}
        self._goals: dict[int, np.ndarray] = {}

    def _free_cell(self, xy: np.ndarray) -> tuple[int, int]:
        ij = np.clip(self.navmap.world_to_cell(xy[None])[0], 0, np.array(self.navmap.free.shape) - 1)
        return int(self._nearest[0][ij[0], ij[1]]), int(self._nearest[1][ij[0], ij[1]])

    def plan(self, start_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
        """World-xy A* path (K, 2) from start to goal, ending exactly at the goal."""
        cells = pyastar2d.astar_path(self.weights, self._free_cell(start_xy), self._free_cell(goal_xy),
                                     allow_diagonal=True)
        if cells is None:
            return np.stack([start_xy, goal_xy])
        return np.concatenate([self.navmap.cell_to_world(cells), goal_xy[None]], axis=0)

    def _target(self, k: int, pos: np.ndarray, goal: np.ndarray) -> np.ndarray:
        path = self._paths.get(k)
        if path is None or np.linalg.norm(self._goals[k] - goal) > self.replan_m:
            path = self._paths[k] = self.plan(pos, goal)
            self._goals[k] = goal
        dist = np.linalg.norm(path - pos, axis=1)
        i = int(np.argmin(dist))
        if dist[i] > 2 * self.replan_m:  # pushed off the path (e.g. sliding along a wall): plan again
            path = self._paths[k] = self.plan(pos, goal)
            dist, i = np.linalg.norm(path - pos, axis=1), 0
        ahead = np.nonzero(dist[i:] >= self.lookahead_m)[0]
        return path[i + ahead[0]] if len(ahead) else path[-1]

    def act(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        pos = obs["positions"].detach().cpu().numpy().astype(np.float64)
        yaw = obs["yaw"].detach().cpu().numpy().astype(np.float64).reshape(-1)
        rho, phi = obs["pointgoal"].detach().cpu().numpy().astype(np.float64).T
        goals = pos + rho[:, None] * np.stack([np.cos(yaw + phi), np.sin(yaw + phi)], axis=1)
        actions = np.full(len(pos), MOVE_FORWARD, dtype=np.int64)
        for k in range(len(pos)):
            target = self._target(k, pos[k], goals[k])
            delta = target - pos[k]
            err = float(_wrap(math.atan2(delta[1], delta[0]) - yaw[k]))
            if abs(err) > TURN_STEP / 2:
                actions[k] = TURN_LEFT if err > 0 else TURN_RIGHT
        return torch.from_numpy(actions)

    def reset(self, done_mask: torch.Tensor | None = None) -> None:
        """Forget the cached paths of finished envs (all when ``done_mask`` is None)."""
        envs = list(self._paths) if done_mask is None else np.nonzero(done_mask.cpu().numpy())[0].tolist()
        for k in envs:
            self._paths.pop(int(k), None)
            self._goals.pop(int(k), None)
