"""Curricula: an A* planner on a scene's navmap and the goal providers built on it.

Public face::

    from curricula import make_curriculum, curriculum_names, register_curriculum, AStarPlanner, NoPathError

    cur = make_curriculum("swp10", bundle.navmap, scale=0.05)
    goals = cur.goal_sequence(start_xy, goal_xy)   # (K, 2) world xy, last row = goal
    cur.episode_done(success)                      # once per finished training episode
    ckpt["curriculum"] = cur.state_dict()          # plain Python values; load_state_dict resumes

``CURRICULUM_NAMES`` is ``curriculum_names()`` at the moment it is read (plugins included).
"""

from .errors import CurriculumError, NoPathError
from .factory import (
    CURRICULA,
    CurriculumSpec,
    curriculum_names,
    curriculum_spec,
    make_curriculum,
    register_curriculum,
    uses_scale,
    waypoints_at_test,
)
from .planner import AStarPlanner, PlannedPath, plan_path
from .providers import AdaptiveCurriculum, Curriculum, FWPCurriculum, SWPCurriculum, WaypointCurriculum
from .schedules import SWP_BOUNDARIES, SWP_STAGES, fwp_fraction, swp_waypoints

__all__ = [
    "CURRICULUM_NAMES",
    "SWP_BOUNDARIES",
    "SWP_STAGES",
    "CURRICULA",
    "AStarPlanner",
    "AdaptiveCurriculum",
    "Curriculum",
    "CurriculumError",
    "CurriculumSpec",
    "FWPCurriculum",
    "NoPathError",
    "PlannedPath",
    "SWPCurriculum",
    "WaypointCurriculum",
    "curriculum_names",
    "curriculum_spec",
    "fwp_fraction",
    "make_curriculum",
    "plan_path",
    "register_curriculum",
    "swp_waypoints",
    "uses_scale",
    "waypoints_at_test",
]


def __getattr__(name: str) -> tuple[str, ...]:
    """``CURRICULUM_NAMES``: the listed curricula now (a plugin registered later is listed from then on)."""
    if name == "CURRICULUM_NAMES":
        return curriculum_names()
    raise AttributeError(f"module 'curricula' has no attribute {name!r}")
