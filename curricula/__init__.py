"""Curricula: an A* planner on a scene's navmap and the goal providers built on it.

Public face::

    from curricula import make_curriculum, CURRICULUM_NAMES, AStarPlanner, NoPathError

    cur = make_curriculum("swp10", bundle.navmap, scale=0.05)
    goals = cur.goal_sequence(start_xy, goal_xy)   # (K, 2) world xy, last row = goal
    cur.episode_done(success)                      # once per finished training episode
    ckpt["curriculum"] = cur.state_dict()          # plain Python values; load_state_dict resumes
"""

from .errors import CurriculumError, NoPathError
from .factory import CURRICULUM_NAMES, make_curriculum, waypoints_at_test
from .planner import AStarPlanner, PlannedPath, plan_path
from .providers import AdaptiveCurriculum, Curriculum, FWPCurriculum, SWPCurriculum, WaypointCurriculum
from .schedules import SWP_BOUNDARIES, SWP_STAGES, fwp_fraction, swp_waypoints

__all__ = [
    "CURRICULUM_NAMES",
    "SWP_BOUNDARIES",
    "SWP_STAGES",
    "AStarPlanner",
    "AdaptiveCurriculum",
    "Curriculum",
    "CurriculumError",
    "FWPCurriculum",
    "NoPathError",
    "PlannedPath",
    "SWPCurriculum",
    "WaypointCurriculum",
    "fwp_fraction",
    "make_curriculum",
    "plan_path",
    "swp_waypoints",
    "waypoints_at_test",
]
