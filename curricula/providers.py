"""Curricula as goal providers: each turns (start, goal) into the episode's goal sequence on its navmap.

``goal_sequence(start_xy, goal_xy) -> (K, 2)`` is called by the env at every reset; the trainer calls
``episode_done(success)`` once per finished training episode. ``state_dict()`` holds plain Python
values only, so it rides in a training checkpoint and ``load_state_dict`` resumes the schedule exactly.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from scene_import.navmap import NavMap

from .errors import CurriculumError
from .planner import SAFETY_MARGIN, AStarPlanner
from .schedules import (
    FWP_END,
    FWP_EPISODES,
    FWP_START,
    SWP_STAGES,
    check_fraction,
    check_n,
    check_scale,
    fwp_fraction,
    swp_boundaries,
    swp_stage,
    swp_stages,
)


class Curriculum:
    """Base goal provider: counts finished episodes; subclasses choose the waypoints.

    Every curriculum takes ``scale`` (checked > 0) so that a preset can pass it to any of them; only
    the episode-driven schedules (SWP, FWP) use it, and say so with ``uses_scale``.
    """

    name = "curriculum"
    uses_scale = False  # whether the goals depend on ``scale`` (two runs differing only in it train the same)

    def __init__(self, navmap: NavMap, scale: float = 1.0) -> None:
        if not isinstance(navmap, NavMap):
            raise CurriculumError(f"a curriculum needs a scene_import NavMap, got {type(navmap).__name__}")
        self.navmap = navmap
        self.scale = check_scale(scale)
        self.planner = AStarPlanner(navmap, margin=SAFETY_MARGIN)  # waypoints keep off the walls
        self.episodes = 0

    # --- goal provider -------------------------------------------------------------------------
    def goal_sequence(self, start_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
        """(K, 2) world xy goals for one episode, K >= 1; the last row is ``goal_xy``."""
        goal = np.asarray(goal_xy, dtype=np.float64)[:2]
        n, f = self.n_waypoints(), self.fraction()
        if n == 1 or f == 1.0:
            self.planner.check_free(goal, "goal")  # the goal must still be on the navmap
            return goal[None].copy()
        path = self.planner.plan(start_xy, goal)
        seq = path.equidistant(n) if n is not None else np.stack([path.point_at_fraction(f), path.points[-1]])
        seq[-1] = goal
        return seq  # points of the path; the env snaps any that rounding left on a blocked cell (NavMap.nearest_free)

    def n_waypoints(self) -> int | None:
        """Current N of a WP-N style curriculum (None for FWP)."""
        return None

    def fraction(self) -> float | None:
        """Current fraction f of FWP (None for WP-N style curricula)."""
        return None

    def stage(self) -> int:
        return 0

    # --- training progress ---------------------------------------------------------------------
    def episode_done(self, success: bool) -> None:
        """Count one finished training episode."""
        self.episodes += 1

    def stage_info(self) -> dict[str, Any]:
        """Stage, current N or f and the finished-episode count, for logging."""
        return {
            "curriculum": self.name,
            "stage": self.stage(),
            "n_waypoints": self.n_waypoints(),
            "fraction": self.fraction(),
            "episodes": self.episodes,
        }

    def config(self) -> dict[str, Any]:
        """The constructor values that the schedule depends on (checked again on resume)."""
        return {}

    def schedule(self) -> list[tuple[str, int | None]]:
        """(stage label, first finished episode of the stage) in order; None where performance decides."""
        return [(self.name.upper() if self.name != "pointnav" else "PointNav", 0)]

    def final_goal_from(self) -> int | None:
        """The episode count from which episodes play the final goal alone (None: never, or performance)."""
        return 0 if self.n_waypoints() == 1 else None

    def final_stage(self) -> int | None:
        """The stage number whose episodes play the final goal alone (None: no stage does, e.g. WP-N)."""
        return 0 if self.n_waypoints() == 1 else None

    def state_dict(self) -> dict[str, Any]:
        return {"curriculum": self.name, "config": self.config(), "episodes": self.episodes}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume from ``state_dict()`` output; a state of another curriculum or setting is an error."""
        if not isinstance(state, dict) or "curriculum" not in state or "episodes" not in state:
            raise CurriculumError(f"curriculum state must be a dict from state_dict(), got {state!r:.200}")
        if state["curriculum"] != self.name:
            raise CurriculumError(f"curriculum state is for {state['curriculum']!r}, not {self.name!r}")
        if state.get("config") != self.config():
            raise CurriculumError(
                f"curriculum state of {self.name!r} was saved with {state.get('config')}, this one has {self.config()}"
            )
        episodes = state["episodes"]
        if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
            raise CurriculumError(f"curriculum state has a bad episode count {episodes!r}")
        self.episodes = episodes


class WaypointCurriculum(Curriculum):
    """WP-N: N equidistant waypoints along the A* path, the last the goal (N = 1 is PointNav)."""

    def __init__(self, navmap: NavMap, n: int, scale: float = 1.0) -> None:
        super().__init__(navmap, scale)
        self.n = check_n(n)
        self.name = "pointnav" if n == 1 else f"wp{n}"

    def n_waypoints(self) -> int:
        return self.n


class SWPCurriculum(Curriculum):
    """SWP-N: WP-N whose N steps down with the finished-episode count (the paper's schedule times scale)."""

    uses_scale = True

    def __init__(self, navmap: NavMap, max_n: int = 10, scale: float = 1.0) -> None:
        super().__init__(navmap, scale)
        self.max_n = check_n(max_n)
        self.stages = swp_stages(max_n)
        self.name = f"swp{max_n}"

    def stage(self) -> int:
        return swp_stage(self.episodes, self.max_n, self.scale)

    def n_waypoints(self) -> int:
        return self.stages[self.stage()]

    def config(self) -> dict[str, Any]:
        return {"scale": self.scale}

    def schedule(self) -> list[tuple[str, int | None]]:
        starts = (0, *swp_boundaries(self.max_n, self.scale))
        return [(f"WP-{n}" if n > 1 else "PointNav", s) for n, s in zip(self.stages, starts, strict=True)]

    def final_goal_from(self) -> int | None:
        return self.schedule()[-1][1]

    def final_stage(self) -> int | None:
        return len(self.stages) - 1 if self.stages[-1] == 1 else None


class FWPCurriculum(Curriculum):
    """FWP: one waypoint at fraction f of the A* path length, then the goal; f rises linearly."""

    name = "fwp"
    uses_scale = True

    def __init__(
        self,
        navmap: NavMap,
        scale: float = 1.0,
        start: float = FWP_START,
        end: float = FWP_END,
        span: int = FWP_EPISODES,
    ) -> None:
        super().__init__(navmap, scale)
        self.start = check_fraction(start, "FWP start fraction")
        self.end = check_fraction(end, "FWP end fraction")
        if self.start > self.end:
            raise CurriculumError(f"FWP start fraction {start} is above its end fraction {end}")
        if isinstance(span, bool) or not isinstance(span, int) or span <= 0:
            raise CurriculumError(f"FWP span {span!r} must be a positive number of episodes")
        self.span = span

    def fraction(self) -> float:
        return fwp_fraction(self.episodes, self.scale, self.start, self.end, self.span)

    def stage(self) -> int:
        """0 while the waypoint moves, 1 once it has reached the end fraction."""
        return int(self.episodes >= self.span * self.scale)

    def config(self) -> dict[str, Any]:
        return {"scale": self.scale, "start": self.start, "end": self.end, "span": self.span}

    def schedule(self) -> list[tuple[str, int | None]]:
        return [(f"FWP f {self.start:.1f}->{self.end:.1f}", 0), (f"FWP f {self.end:.1f}", self._end_episode())]

    def final_goal_from(self) -> int | None:
        return self._end_episode() if self.end == 1.0 else None

    def final_stage(self) -> int | None:
        return 1 if self.end == 1.0 else None

    def _end_episode(self) -> int:
        return int(round(self.span * self.scale))


class AdaptiveCurriculum(Curriculum):
    """SWP stages advanced by performance: next stage once the rolling success rate over the last
    ``window`` episodes of the stage reaches ``threshold``; never goes back."""

    name = "adaptive"

    def __init__(
        self,
        navmap: NavMap,
        scale: float = 1.0,
        window: int = 200,
        threshold: float = 0.8,
        stages: tuple[int, ...] = SWP_STAGES,
    ) -> None:
        super().__init__(navmap, scale)
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise CurriculumError(f"adaptive window {window!r} must be a positive number of episodes")
        self.window = window
        self.threshold = check_fraction(threshold, "adaptive success threshold")
        stages = tuple(stages)
        if not stages or any(check_n(s) <= t for s, t in zip(stages, stages[1:], strict=False)):
            raise CurriculumError(f"adaptive stages {stages!r} must be waypoint counts in 1..10, strictly falling")
        self.stages = stages
        self._stage = 0
        self.episodes_in_stage = 0
        self.recent: deque[bool] = deque(maxlen=window)

    def stage(self) -> int:
        return self._stage

    def n_waypoints(self) -> int:
        return self.stages[self._stage]

    def success_rate(self) -> float | None:
        """Rolling success rate over the last ``window`` episodes of this stage (None before any)."""
        return sum(self.recent) / len(self.recent) if self.recent else None

    def episode_done(self, success: bool) -> None:
        super().episode_done(success)
        self.episodes_in_stage += 1
        self.recent.append(bool(success))
        last = self._stage == len(self.stages) - 1
        if not last and self.episodes_in_stage >= self.window and self.success_rate() >= self.threshold:
            self._stage += 1
            self.episodes_in_stage = 0
            self.recent.clear()

    def stage_info(self) -> dict[str, Any]:
        return {**super().stage_info(), "success_rate": self.success_rate()}

    def config(self) -> dict[str, Any]:
        return {"window": self.window, "threshold": self.threshold, "stages": list(self.stages)}

    def schedule(self) -> list[tuple[str, int | None]]:
        return [(f"WP-{n}" if n > 1 else "PointNav", 0 if k == 0 else None) for k, n in enumerate(self.stages)]

    def final_goal_from(self) -> int | None:
        return None

    def final_stage(self) -> int | None:
        return len(self.stages) - 1 if self.stages[-1] == 1 else None

    def state_dict(self) -> dict[str, Any]:
        return {
            **super().state_dict(),
            "stage": self._stage,
            "episodes_in_stage": self.episodes_in_stage,
            "recent": [bool(s) for s in self.recent],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        stage, in_stage, recent = state.get("stage"), state.get("episodes_in_stage"), state.get("recent")
        if not isinstance(stage, int) or not 0 <= stage < len(self.stages):
            raise CurriculumError(f"adaptive curriculum state has a bad stage {stage!r}")
        if not isinstance(in_stage, int) or not 0 <= in_stage <= self.episodes:
            raise CurriculumError(f"adaptive curriculum state has a bad episodes_in_stage {in_stage!r}")
        if not isinstance(recent, list) or len(recent) > min(self.window, in_stage):
            raise CurriculumError(f"adaptive curriculum state has a bad success window ({len(recent or [])} entries)")
        self._stage, self.episodes_in_stage = stage, in_stage
        self.recent = deque((bool(s) for s in recent), maxlen=self.window)
