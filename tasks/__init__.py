"""PointNav tasks on ManiSkill: ``import tasks`` registers ``PointNav-v1``.

The transfer task (``benchmark run --task pointnav_tl``) is ``PointNav-v1`` on the transfer home, fine-tuned from
another home's policy and VAE: the scene is the env's ``scene`` argument, so no env id of its own.

Public face::

    from tasks import make_env, bundle_env, GoalProvider, FinalGoalProvider, make_episodes, load_episodes, save_episodes
    from tasks import pointnav_env_ids, check_actions, register_metric   # env ids, the action check, metrics
"""

from scene_import.render_device import configure_vulkan

configure_vulkan()  # before sapien is first imported

from .actions import InvalidAction, check_actions  # noqa: E402
from .episodes import Episode, load_episodes, make_episodes, save_episodes  # noqa: E402
from .errors import TaskError  # noqa: E402
from .goals import FinalGoalProvider, GoalProvider  # noqa: E402
from .metric_plugins import register_metric  # noqa: E402
from .motion import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT  # noqa: E402
from .pointnav_env import PointNavEnv  # noqa: E402
from .vector import PointNavVecEnv, bundle_env, env_class, make_env, pointnav_env_ids  # noqa: E402

__all__ = [
    "MOVE_FORWARD",
    "STOP",
    "TURN_LEFT",
    "TURN_RIGHT",
    "Episode",
    "FinalGoalProvider",
    "GoalProvider",
    "InvalidAction",
    "PointNavEnv",
    "PointNavVecEnv",
    "TaskError",
    "bundle_env",
    "check_actions",
    "env_class",
    "load_episodes",
    "make_env",
    "make_episodes",
    "pointnav_env_ids",
    "register_metric",
    "save_episodes",
]
