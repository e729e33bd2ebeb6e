"""Kinematic motion and geodesic look-ups on a navmap, batched in torch (CPU or CUDA).

A forward move samples its segment on the free cells; a blocked move slides along x or y (as on a
navmesh, walls here are axis-aligned) or stays, and counts a collision either way.
Each torch function has a numpy twin (``*_np``) for the CPU backend, where one env steps a batch of one
and torch's per-op overhead costs more than the arithmetic. The twins give bit-identical results: the
same float32 operations in the same order, with trigonometry and norms left to torch (``cos_sin_np``,
``norm_np``), whose kernels round differently from numpy's.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy import ndimage

from scene_import import NavMap

FORWARD_STEP = 0.25  # meters
TURN_STEP = math.radians(10.0)
MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, STOP = 0, 1, 2, 3


class TorchNavMap:
    """A navmap's free grid on a torch device, with point and segment tests."""

    def __init__(self, navmap: NavMap, device: torch.device | str = "cpu") -> None:
        self.navmap = navmap
        self.device = torch.device(device)
        self.free = torch.as_tensor(navmap.free, dtype=torch.bool, device=self.device)
        self.origin = torch.as_tensor(navmap.origin, dtype=torch.float32, device=self.device)
        self.res = float(navmap.resolution)
        self.slide_masks = torch.tensor([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]], device=self.device)
        self.free_np = np.ascontiguousarray(navmap.free, dtype=bool)
        self.origin_np = self.origin.cpu().numpy()
        self.slide_masks_np = self.slide_masks.cpu().numpy()
        self._ts_np: dict[int, np.ndarray] = {}
        # nearest free cell of every cell, to snap waypoints that fall just off the free space
        _, idx = ndimage.distance_transform_edt(~navmap.free, return_indices=True)
        self._nearest = np.stack(idx, axis=-1)

    def cells(self, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Cell indices (i, j) of world points (..., 2) and whether they lie in the grid."""
        ij = torch.floor((xy - self.origin) / self.res).long()
        i, j = ij[..., 0], ij[..., 1]
        ok = (i >= 0) & (j >= 0) & (i < self.free.shape[0]) & (j < self.free.shape[1])
        return i.clamp(0, self.free.shape[0] - 1), j.clamp(0, self.free.shape[1] - 1), ok

    def cells_np(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``cells`` on float32 numpy points."""
        ij = np.floor((xy - self.origin_np) / np.float32(self.res)).astype(np.int64)
        i, j = ij[..., 0], ij[..., 1]
        nx, ny = self.free_np.shape
        ok = (i >= 0) & (j >= 0) & (i < nx) & (j < ny)
        return np.clip(i, 0, nx - 1), np.clip(j, 0, ny - 1), ok

    def is_free(self, xy: torch.Tensor) -> torch.Tensor:
        i, j, ok = self.cells(xy)
        return ok & self.free[i, j]

    def is_free_np(self, xy: np.ndarray) -> np.ndarray:
        i, j, ok = self.cells_np(xy)
        return ok & self.free_np[i, j]

    def _samples(self, length: float) -> int:
        return max(2, int(math.ceil(length / (0.5 * self.res))) + 1)

    def segment_free(self, start: torch.Tensor, delta: torch.Tensor, length: float) -> torch.Tensor:
        """(N,) whether every point of the segments start -> start + delta (at most ``length`` m) is free."""
        t = torch.linspace(0.0, 1.0, self._samples(length), device=self.device)
        pts = start[:, None, :] + t[None, :, None] * delta[:, None, :]
        return self.is_free(pts).all(dim=1)

    def segment_free_np(self, start: np.ndarray, delta: np.ndarray, length: float) -> np.ndarray:
        """``segment_free`` on float32 numpy arrays (the same sample points as torch's ``linspace``)."""
        n = self._samples(length)
        if n not in self._ts_np:
            self._ts_np[n] = torch.linspace(0.0, 1.0, n).numpy()
        pts = start[:, None, :] + self._ts_np[n][None, :, None] * delta[:, None, :]
        return self.is_free_np(pts).all(axis=1)

    def snap(self, xy: np.ndarray) -> np.ndarray:
        """World points (K, 2) moved to the centre of the nearest free cell when they are not free."""
        xy = np.asarray(xy, dtype=np.float64).copy()
        nav = self.navmap
        ij = np.clip(nav.world_to_cell(xy), 0, np.array(nav.shape) - 1)
        bad = ~nav.is_free(xy)
        if bad.any():
            xy[bad] = nav.cell_to_world(self._nearest[ij[bad, 0], ij[bad, 1]])
        return xy


Tensors3 = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
NdArrays3 = tuple[np.ndarray, np.ndarray, np.ndarray]


def cos_sin_np(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of a float32 array, rounded as torch rounds them."""
    t = torch.from_numpy(x)
    return torch.cos(t).numpy(), torch.sin(t).numpy()


def norm_np(v: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis of a float32 array, rounded as torch's ``norm`` rounds it."""
    return torch.from_numpy(np.ascontiguousarray(v)).norm(dim=-1).numpy()


def move(nav: TorchNavMap, pos: torch.Tensor, yaw: torch.Tensor, action: torch.Tensor,
         step: float = FORWARD_STEP, turn: float = TURN_STEP) -> Tensors3:
    """Apply discrete actions to (N, 2) positions and (N,) yaws: (new_pos, new_yaw, collided (N,) bool)."""
    fwd = action == MOVE_FORWARD
    new_yaw = yaw + turn * ((action == TURN_LEFT).float() - (action == TURN_RIGHT).float())
    new_yaw = torch.remainder(new_yaw + math.pi, 2 * math.pi) - math.pi
    delta = step * torch.stack([torch.cos(yaw), torch.sin(yaw)], dim=-1)
    # candidates: the full move, its x part, its y part -> (N, 3, 2), tested in one batch
    cand = delta[:, None, :] * nav.slide_masks
    ok = nav.segment_free(pos[:, None, :].expand_as(cand).reshape(-1, 2), cand.reshape(-1, 2), step)
    ok = ok.reshape(-1, 3)
    x_first = delta[:, 0].abs() >= delta[:, 1].abs()
    use_x = ok[:, 1] & (x_first | ~ok[:, 2])
    slide_y = torch.where(ok[:, 2:3], cand[:, 2], torch.zeros_like(delta))
    slide = torch.where(use_x[:, None], cand[:, 1], slide_y)
    moved = torch.where(ok[:, :1], delta, slide)
    new_pos = torch.where(fwd[:, None], pos + moved, pos)
    return new_pos, new_yaw, fwd & ~ok[:, 0]


def move_np(nav: TorchNavMap, pos: np.ndarray, yaw: np.ndarray, action: np.ndarray,
            step: float = FORWARD_STEP, turn: float = TURN_STEP) -> NdArrays3:
    """``move`` on numpy: float32 positions (N, 2) and yaws (N,), int actions (N,)."""
    f32 = np.float32
    fwd = action == MOVE_FORWARD
    sign = (action == TURN_LEFT).astype(f32) - (action == TURN_RIGHT).astype(f32)
    new_yaw = yaw + f32(turn) * sign
    new_yaw = np.remainder(new_yaw + f32(math.pi), f32(2 * math.pi)) - f32(math.pi)
    delta = f32(step) * np.stack(cos_sin_np(yaw), axis=-1)
    cand = delta[:, None, :] * nav.slide_masks_np
    starts = np.broadcast_to(pos[:, None, :], cand.shape).reshape(-1, 2)
    ok = nav.segment_free_np(starts, cand.reshape(-1, 2), step).reshape(-1, 3)
    x_first = np.abs(delta[:, 0]) >= np.abs(delta[:, 1])
    use_x = ok[:, 1] & (x_first | ~ok[:, 2])
    slide_y = np.where(ok[:, 2:3], cand[:, 2], f32(0.0))
    slide = np.where(use_x[:, None], cand[:, 1], slide_y)
    moved = np.where(ok[:, :1], delta, slide)
    new_pos = np.where(fwd[:, None], pos + moved, pos)
    return new_pos, new_yaw, fwd & ~ok[:, 0]


class FieldStack:
    """Geodesic distance fields (N envs x K goals) as one tensor, for batched look-ups."""

    def __init__(self, nav: TorchNavMap, num_envs: int) -> None:
        self.nav = nav
        self.fields = torch.full((num_envs, 1, *nav.free.shape), float("inf"), device=nav.device)
        self.goals = torch.zeros((num_envs, 1, 2), device=nav.device)

    def set(self, env: int, goals: np.ndarray, fields: list[np.ndarray]) -> None:
        """Install one env's goal sequence (K, 2) and its K fields; grows the K dimension if needed."""
        k = len(goals)
        if k > self.fields.shape[1]:
            extra = k - self.fields.shape[1]
            n = self.fields.shape[0]
            self.fields = torch.cat([self.fields, self.fields.new_full((n, extra, *self.fields.shape[2:]),
                                                                       float("inf"))], dim=1)
            self.goals = torch.cat([self.goals, self.goals.new_zeros((n, extra, 2))], dim=1)
        self.fields[env, :k] = torch.as_tensor(np.stack(fields), dtype=torch.float32, device=self.nav.device)
        self.goals[env, :k] = torch.as_tensor(goals, dtype=torch.float32, device=self.nav.device)

    def distance(self, pos: torch.Tensor, goal_idx: torch.Tensor) -> torch.Tensor:
        """Geodesic distance from each env's position (N, 2) to its goals ``goal_idx`` ((N,) or (N, M)).

        Same rule as ``scene_import.DistanceField``: straight line within 1.5 cells of the goal.
        """
        i, j, ok = self.nav.cells(pos)
        env = torch.arange(pos.shape[0], device=pos.device)
        if goal_idx.ndim == 2:
            env, i, j, ok = env[:, None], i[:, None], j[:, None], ok[:, None]
        d = self.fields[env, goal_idx, i, j]
        here = pos.reshape(pos.shape[0], *([1] * (goal_idx.ndim - 1)), 2)
        euclid = (here - self.goals[env, goal_idx]).norm(dim=-1)
        res = self.nav.res
        d = torch.where(d <= 1.5 * res, euclid, d + 0.5 * res)
        return torch.where(ok, d, torch.full_like(d, float("inf")))

    def distance_np(self, pos: np.ndarray, goal_idx: np.ndarray) -> np.ndarray:
        """``distance`` on numpy (CPU tensors only): float32 positions (N, 2), goal indices (N, M) -> (N, M)."""
        fields, goals = self.fields.numpy(), self.goals.numpy()
        i, j, ok = self.nav.cells_np(pos)
        env = np.arange(pos.shape[0])[:, None]
        d = fields[env, goal_idx, i[:, None], j[:, None]]
        euclid = norm_np(pos[:, None, :] - goals[env, goal_idx])
        res = self.nav.res
        d = np.where(d <= np.float32(1.5 * res), euclid, d + np.float32(0.5 * res))
        return np.where(ok[:, None], d, np.float32(np.inf))
