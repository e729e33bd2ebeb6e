"""Distance fields for an episode's goals, cached: the final goal's whole field, a waypoint's near field.

The reward is the drop in geodesic distance to the *current* goal, so every goal of an episode needs a field.
A final goal gets the whole fast-marching field (kept in an LRU: training episodes repeat their goals). A
waypoint of a curriculum is only ever approached from its neighbourhood, and one full field per waypoint
(~9 ms on a 216 x 219 grid) would cost more than the rest of a training step: a waypoint's field is exact up to
``band`` metres (the distance from the previous goal plus ``WAYPOINT_MARGIN``) and reads ``band`` beyond it.
It is computed on the window that holds every point within ``band`` (a geodesic no longer than ``band`` cannot
leave it), with scikit-fmm's narrow band, about 5x faster.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import skfmm

from scene_import import DistanceField, NavMap

WAYPOINT_MARGIN = 2.5  # metres of exact field beyond the previous goal's distance


class GoalFieldCache:
    """``fields(goals, start)``: one (nx, ny) float field per goal of a sequence; LRU over final goals."""

    def __init__(self, navmap: NavMap, capacity: int = 128) -> None:
        self.navmap = navmap
        self.capacity = int(capacity)
        self._final: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()

    def final_field(self, goal_xy: np.ndarray) -> np.ndarray:
        """The whole geodesic field of a final goal (inf off its island), cached by goal cell."""
        key = tuple(int(v) for v in self.navmap.world_to_cell(goal_xy))
        field = self._final.get(key)
        if field is None:
            field = DistanceField(self.navmap, goal_xy).field.astype(np.float32)
            self._final[key] = field
            if len(self._final) > self.capacity:
                self._final.popitem(last=False)
        self._final.move_to_end(key)
        return field

    def waypoint_field(self, goal_xy: np.ndarray, band: float) -> np.ndarray:
        """Geodesic distance to a waypoint, exact up to ``band`` metres and ``band`` beyond."""
        nav = self.navmap
        gi, gj = (int(v) for v in nav.world_to_cell(goal_xy))
        if not (nav.in_grid(np.array([gi, gj])) and nav.free[gi, gj]):
            return self.final_field(goal_xy)  # DistanceField raises the error that names the point
        r = int(np.ceil(band / nav.resolution)) + 2
        i0, j0 = max(0, gi - r), max(0, gj - r)
        i1, j1 = min(nav.shape[0], gi + r + 1), min(nav.shape[1], gj + r + 1)
        off = nav.islands[i0:i1, j0:j1] != nav.islands[gi, gj]
        phi = np.ones(off.shape)
        phi[gi - i0, gj - j0] = -1.0
        near = skfmm.distance(np.ma.MaskedArray(phi, off), dx=nav.resolution, narrow=band)
        window = np.asarray(np.ma.filled(near, band), dtype=np.float32)
        window = np.minimum(np.where(off, band, window), band)
        window[gi - i0, gj - j0] = 0.0
        field = np.full(nav.shape, band, dtype=np.float32)
        field[nav.islands != nav.islands[gi, gj]] = np.inf
        field[i0:i1, j0:j1] = np.where(off, field[i0:i1, j0:j1], window)
        return field

    def fields(self, goals: np.ndarray, start_xy: np.ndarray) -> list[np.ndarray]:
        """Fields of a goal sequence (K, 2): waypoints near-field, the last goal whole."""
        out = []
        prev = np.asarray(start_xy, dtype=np.float64)[:2]
        for k, goal in enumerate(np.asarray(goals, dtype=np.float64)):
            if k == len(goals) - 1:
                out.append(self.final_field(goal))
            else:
                out.append(self.waypoint_field(goal, float(np.linalg.norm(goal - prev)) + WAYPOINT_MARGIN))
            prev = goal
        return out
