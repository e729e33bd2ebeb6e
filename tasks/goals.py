"""Goal providers: what the env asks, at each episode reset, for the episode's sequence of goals.

Curricula implement the same protocol (WP-N, SWP-N, FWP); the env only needs ``goal_sequence``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .errors import TaskError


@runtime_checkable
class GoalProvider(Protocol):
    """Gives one episode's goals; the env switches to the next goal within 0.2 m of the current one."""

    def goal_sequence(self, start_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
        """(K, 2) world xy goals for one episode, K >= 1, the last row is goal_xy."""
        ...


class FinalGoalProvider:
    """PointNav (WP-1): the episode's goal alone."""

    def goal_sequence(self, start_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
        return np.asarray(goal_xy, dtype=np.float64).reshape(1, 2)


def checked_goal_sequence(provider: GoalProvider, start_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
    """Call ``provider`` and check what it returns: a finite (K, 2) array ending at ``goal_xy``."""
    goals = np.asarray(provider.goal_sequence(np.asarray(start_xy), np.asarray(goal_xy)), dtype=np.float64)
    name = type(provider).__name__
    if goals.ndim != 2 or goals.shape[1] != 2 or len(goals) == 0:
        raise TaskError(f"goal provider {name} returned shape {goals.shape}, expected (K, 2) with K >= 1")
    if not np.all(np.isfinite(goals)):
        raise TaskError(f"goal provider {name} returned non-finite goals {goals.round(3).tolist()}")
    if np.linalg.norm(goals[-1] - np.asarray(goal_xy)[:2]) > 1e-3:
        raise TaskError(
            f"goal provider {name}: last goal {goals[-1].round(3).tolist()} is not the episode's goal "
            f"{np.asarray(goal_xy)[:2].round(3).tolist()}"
        )
    return goals
