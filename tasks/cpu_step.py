"""The PointNav step on the CPU backend: the env's torch arithmetic on float32 scalars, for one env.

ManiSkill's CPU backend holds one env per instance, so the env's batched torch step runs on batches of
one, where torch's per-op overhead (microseconds) costs far more than the arithmetic. ``CpuStepper``
works on numpy views of the env's state tensors (written in place) with ``numpy.float32`` scalars and
reproduces the torch step bit for bit: the same float32 operations in the same order, and torch's own
kernels (on preallocated one-element tensors) for cos, sin, atan2 and norms, which numpy rounds differently.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import sapien
import torch

from . import metrics
from .motion import FORWARD_STEP, MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, TURN_STEP, FieldStack, TorchNavMap

F32 = np.float32
PI, TWO_PI = F32(math.pi), F32(2 * math.pi)
STATE_KEYS = ("pos", "yaw", "d0", "prev_d", "path", "collisions", "reward", "goal_idx", "n_goals",
              "episode_idx", "stopped", "d_final")


class TorchMath:
    """cos, sin, atan2 and 2-d norms of float32 scalars through torch's kernels, on reused tensors."""

    def __init__(self) -> None:
        self.a, self.b, self.out = torch.zeros(1), torch.zeros(1), torch.zeros(3)
        self.vec, self.vec3 = torch.zeros((1, 2)), torch.zeros((1, 3, 2))
        self.a_np, self.b_np, self.out_np = self.a.numpy(), self.b.numpy(), self.out.numpy()
        self.vec_np, self.vec3_np = self.vec.numpy(), self.vec3.numpy()

    def cos_sin(self, x: np.float32) -> tuple[np.float32, np.float32]:
        self.a_np[0] = x
        torch.cos(self.a, out=self.out[:1])
        torch.sin(self.a, out=self.b)
        return self.out_np[0], self.b_np[0]

    def norm(self, dx: np.float32, dy: np.float32) -> np.float32:
        self.vec_np[0] = dx, dy
        torch.linalg.vector_norm(self.vec, dim=-1, out=self.out[:1])
        return self.out_np[0]

    def norm3(self, vecs: np.ndarray) -> np.ndarray:
        """Norms of three 2-d vectors (3, 2), as torch's ``norm`` of a (1, 3, 2) tensor."""
        self.vec3_np[0] = vecs
        torch.linalg.vector_norm(self.vec3, dim=-1, out=self.out[None])
        return self.out_np

    def atan2_norm(self, dx: np.float32, dy: np.float32) -> tuple[np.float32, np.float32]:
        """atan2(dy, dx) and the norm of (dx, dy)."""
        self.vec_np[0] = dx, dy
        torch.atan2(self.vec[:, 1], self.vec[:, 0], out=self.b)
        torch.linalg.vector_norm(self.vec, dim=-1, out=self.out[:1])
        return self.b_np[0], self.out_np[0]


class CpuStepper:
    """Steps, observes and evaluates one CPU env through numpy views of its state tensors."""

    def __init__(self, nav: TorchNavMap, fields: FieldStack, state: dict[str, torch.Tensor],
                 stop_action: bool, eye_z: float, slack_reward: float, success_reward: float) -> None:
        if state["yaw"].shape != (1,):
            raise ValueError(f"CpuStepper steps one env, got state for {state['yaw'].shape[0]}")
        self.nav, self.fields, self.stop_action = nav, fields, stop_action
        self.s = SimpleNamespace(**{k: state[k].numpy() for k in STATE_KEYS})  # views: written in place
        self.eye_z, self.slack, self.bonus = F32(eye_z), F32(slack_reward), F32(success_reward)
        self.turn = {TURN_LEFT: F32(TURN_STEP), TURN_RIGHT: -F32(TURN_STEP)}
        self.step_m = F32(FORWARD_STEP)
        self.res, self.near, self.half = F32(nav.res), F32(1.5 * nav.res), F32(0.5 * nav.res)
        self.ox, self.oy = nav.origin_np
        self.shape = nav.free_np.shape
        self.t = [F32(v) for v in torch.linspace(0.0, 1.0, nav.samples(FORWARD_STEP)).numpy()]
        self.free = nav.free_np.tolist()
        self.math = TorchMath()

    # ---------------------------------------------------------------- motion and look-ups
    def _cell(self, x: np.float32, y: np.float32) -> tuple[int, int, bool]:
        i, j = math.floor((x - self.ox) / self.res), math.floor((y - self.oy) / self.res)
        ok = 0 <= i < self.shape[0] and 0 <= j < self.shape[1]
        return i, j, ok

    def _segment_free(self, x: np.float32, y: np.float32, dx: np.float32, dy: np.float32) -> bool:
        for t in self.t:
            i, j, ok = self._cell(x + t * dx, y + t * dy)
            if not (ok and self.free[i][j]):
                return False
        return True

    def _forward(self, x: np.float32, y: np.float32, yaw: np.float32) -> tuple[np.float32, np.float32, bool]:
        """``motion.move`` for MOVE_FORWARD: the new position and whether the move collided."""
        c, s = self.math.cos_sin(yaw)
        dx, dy = self.step_m * c, self.step_m * s
        if self._segment_free(x, y, dx, dy):
            return x + dx, y + dy, False
        zx, zy = F32(0) * dx, F32(0) * dy  # the slide candidates' zeroed components, signed as torch's
        ok_x, ok_y = self._segment_free(x, y, dx, zy), self._segment_free(x, y, zx, dy)
        if ok_x and (abs(dx) >= abs(dy) or not ok_y):
            return x + dx, y + zy, True
        if ok_y:
            return x + zx, y + dy, True
        return x + F32(0), y + F32(0), True

    def _distances(self, x: np.float32, y: np.float32, goals: tuple[int, int, int]) -> list[np.float32]:
        """``FieldStack.distance`` from (x, y) to three of env 0's goals."""
        i, j, ok = self._cell(x, y)
        if not ok:
            return [F32(np.inf)] * 3
        g = self.fields.goals_np[0, list(goals)]
        euclid = self.math.norm3(np.array([[x, y]], dtype=F32) - g)
        out = []
        for k, goal in enumerate(goals):
            d = self.fields.fields_np[0, goal, i, j]
            out.append(euclid[k] if d <= self.near else d + self.half)
        return out

    # ---------------------------------------------------------------- the env's hooks
    def step(self, action: int) -> None:
        """One kinematic step for an int action: motion, path, goal switching, reward."""
        s = self.s
        x, y = s.pos[0]
        yaw = s.yaw[0]
        new_yaw = (yaw + self.turn.get(action, F32(0)) + PI) % TWO_PI - PI
        if action == MOVE_FORWARD:
            nx, ny, collided = self._forward(x, y, yaw)
            s.path[0] = s.path[0] + self.math.norm(nx - x, ny - y)
            s.collisions[0] = s.collisions[0] + F32(collided)
        else:  # turns and STOP leave the position: the path grows by norm(0) = 0 exactly
            nx, ny = x, y
        s.stopped[0] |= action == STOP
        goal, last = int(s.goal_idx[0]), int(s.n_goals[0]) - 1
        d_cur, d_next, d_final = self._distances(nx, ny, (goal, min(goal + 1, last), last))
        reached = d_cur < F32(metrics.SUCCESS_DISTANCE)
        success = goal == last and reached and (bool(s.stopped[0]) or not self.stop_action)
        s.reward[0] = s.prev_d[0] - d_cur + self.slack + self.bonus * F32(success)
        advance = reached and goal != last
        s.goal_idx[0] = goal + advance
        s.prev_d[0] = d_next if advance else d_cur
        s.d_final[0] = d_final
        s.pos[0] = nx, ny
        s.yaw[0] = new_yaw

    def body_pose(self) -> sapien.Pose:
        """The camera body's pose: what ``Actor.set_pose`` builds from the env's torch pose."""
        s = self.s
        c, si = self.math.cos_sin(s.yaw[0] / F32(2))
        zero = F32(0) * s.yaw[0]
        return sapien.Pose(np.array([s.pos[0, 0], s.pos[0, 1], self.eye_z], dtype=F32),
                           np.array([c, zero, zero, si], dtype=F32))

    def pointgoal_heading(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(rho, phi) to the current goal in the agent frame (1, 2) and the heading (1, 1), as torch."""
        s = self.s
        gx, gy = self.fields.goals_np[0, s.goal_idx[0]]
        x, y = s.pos[0]
        bearing, rho = self.math.atan2_norm(gx - x, gy - y)
        phi = (bearing - s.yaw[0] + PI) % TWO_PI - PI
        return torch.from_numpy(np.array([[rho, phi]], dtype=F32)), torch.from_numpy(s.yaw[:, None].copy())

    def evaluation(self) -> dict[str, torch.Tensor]:
        """The env's ``evaluate`` dict (habitat-lab metrics of the current state), as fresh torch tensors."""
        s = self.s
        d, d0, path, stopped = s.d_final[0], s.d0[0], s.path[0], bool(s.stopped[0])
        success = bool(metrics.success(d, stopped if self.stop_action else None))
        fresh = lambda a: torch.from_numpy(a.copy())  # noqa: E731
        one = lambda v, dtype=F32: torch.from_numpy(np.array([v], dtype=dtype))  # noqa: E731
        return {"success": one(success, bool), "fail": one(self.stop_action and stopped and not success, bool),
                "spl": one(metrics.spl(F32(success), d0, path)), "softspl": one(metrics.softspl(d, d0, path)),
                "distance_to_goal": fresh(s.d_final), "path_length": fresh(s.path),
                "collisions": fresh(s.collisions), "geodesic_distance": fresh(s.d0),
                "goal_index": fresh(s.goal_idx), "episode_index": fresh(s.episode_idx),
                "positions": fresh(s.pos), "yaw": fresh(s.yaw)}
