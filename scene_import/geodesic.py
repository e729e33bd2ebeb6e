"""Geodesic distances over a navmap: a fast-marching distance field from a goal (scikit-fmm)."""

from __future__ import annotations

import numpy as np
import skfmm

from .errors import SceneError
from .navmap import NavMap


class DistanceField:
    """Geodesic distance (m) from one goal to every free cell of the goal's island; inf elsewhere."""

    def __init__(self, navmap: NavMap, goal_xy: np.ndarray) -> None:
        self.navmap = navmap
        self.goal_xy = np.asarray(goal_xy, dtype=np.float64)[:2]
        ij = navmap.world_to_cell(self.goal_xy)
        if not navmap.in_grid(ij) or not navmap.free[ij[0], ij[1]]:
            raise SceneError(f"goal {self.goal_xy.round(3).tolist()} is not on a free cell of the navmap")
        self.island = int(navmap.islands[ij[0], ij[1]])
        mask = navmap.islands != self.island
        phi = np.ones(navmap.shape)
        phi[ij[0], ij[1]] = -1.0
        phi = np.ma.MaskedArray(phi, mask)
        dist = skfmm.distance(phi, dx=navmap.resolution)
        field = np.full(navmap.shape, np.inf)
        field[~mask] = np.asarray(dist.filled(np.inf))[~mask]
        # the zero level set sits half a cell around the goal cell; add the goal's offset in its cell
        field[ij[0], ij[1]] = 0.0
        self.field = field
        self._goal_cell_centre = navmap.cell_to_world(ij)

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """Geodesic distance from world points (..., 2) to the goal; inf off the goal's island."""
        xy = np.asarray(xy, dtype=np.float64)[..., :2]
        ij = self.navmap.world_to_cell(xy)
        ok = self.navmap.in_grid(ij)
        out = np.full(ij.shape[:-1], np.inf)
        cells = ij[ok]
        d = self.field[cells[..., 0], cells[..., 1]]
        near = d <= 1.5 * self.navmap.resolution
        # within a cell or two of the goal the grid is too coarse: use the straight line
        d = np.where(near, np.linalg.norm(xy[ok] - self.goal_xy, axis=-1), d + 0.5 * self.navmap.resolution)
        out[ok] = d
        return out


def geodesic_distance(navmap: NavMap, a_xy: np.ndarray, b_xy: np.ndarray) -> float:
    """Geodesic distance between two world points (inf if on different islands)."""
    return float(DistanceField(navmap, b_xy)(np.asarray(a_xy)[None])[0])
