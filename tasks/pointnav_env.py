"""``PointNav-v1``: a ManiSkill ``BaseEnv`` with no robot, a kinematic body carrying an RGB-D camera.

Habitat semantics: MOVE_FORWARD 0.25 m, TURN_LEFT / TURN_RIGHT 10 deg, STOP with ``stop_action=True``
(otherwise the episode succeeds as soon as the agent is within 0.2 m of the final goal), 500 steps.
All state is batched in torch over ``num_envs`` so the ManiSkill GPU backend works. On the CPU backend
(one env per instance) ``cpu_step.CpuStepper`` runs the same arithmetic on float32 scalars through numpy
views of those tensors (bit-identical results), because torch's per-op cost dominates a batch of one.
No physics step is taken: nothing in the scene is dynamic and the body is moved kinematically.
"""

from __future__ import annotations

from collections import OrderedDict

import gymnasium as gym
import numpy as np
import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.pose import Pose
from mani_skill.utils.structs.types import SimConfig

from scene_import import DistanceField, SceneBundle
from scene_import.maniskill_scene import BundleSceneBuilder
from scene_import.render_device import require_render_device
from scene_import.sapien_scene import CAMERA_FOV_DEG, CAMERA_HEIGHT, MAX_DEPTH, picture_to_frame

from . import metrics
from .cpu_step import STATE_KEYS, CpuStepper
from .episodes import Episode, default_episodes_path, load_episodes, make_episodes
from .errors import TaskError
from .goals import FinalGoalProvider, GoalProvider, checked_goal_sequence
from .motion import STOP, FieldStack, TorchNavMap, move

MAX_EPISODE_STEPS = 500
SLACK_REWARD = -0.01
SUCCESS_REWARD = 10.0
DEFAULT_EPISODES = 500  # episodes sampled in memory when a split has no file yet
FIELD_CACHE = 128  # distance fields kept across episodes (keyed by goal cell)


def resolve_episodes(bundle: SceneBundle, episodes, split: str, seed: int = 0) -> list[Episode]:
    """Episodes from a list, a file, the split's default file, or (no file) sampled in memory."""
    if isinstance(episodes, list):
        return episodes
    if episodes is not None:
        return load_episodes(episodes, bundle)
    path = default_episodes_path(bundle, split)
    if path.is_file():
        return load_episodes(path, bundle)
    return make_episodes(bundle, split, DEFAULT_EPISODES, seed)


@register_env("PointNav-v1", max_episode_steps=MAX_EPISODE_STEPS)
class PointNavEnv(BaseEnv):
    """RGB-D PointNav in a scene bundle (see the module docstring)."""

    SUPPORTED_ROBOTS = ["none"]
    SUPPORTED_REWARD_MODES = ("dense", "sparse", "none")
    max_episode_steps = MAX_EPISODE_STEPS

    def __init__(self, *args, scene: str = "quantico-0", episodes=None, split: str = "train",
                 data_root=None, goal_provider: GoalProvider | None = None, stop_action: bool = False,
                 sensor_width: int = 64, sensor_height: int = 64, robot_uids: str = "none",
                 episode_seed: int = 0, **kwargs) -> None:
        require_render_device()
        if robot_uids != "none":
            raise TaskError(f"PointNav has no robot: robot_uids must be 'none', got {robot_uids!r}")
        if sensor_width < 8 or sensor_height < 8:
            raise TaskError(f"sensor size {sensor_width}x{sensor_height} is too small (at least 8x8)")
        self.bundle = SceneBundle.load(scene, data_root)
        self.navmap = self.bundle.navmap
        self.episodes = resolve_episodes(self.bundle, episodes, split, episode_seed)
        self.goal_provider = goal_provider or FinalGoalProvider()
        self.stop_action = bool(stop_action)
        self.num_actions = 4 if self.stop_action else 3
        self.sensor_size = (int(sensor_width), int(sensor_height))
        self._pick_rng = np.random.default_rng(episode_seed)
        self._field_cache: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()
        super().__init__(*args, robot_uids="none", **kwargs)
        self.single_action_space = gym.spaces.Discrete(self.num_actions)
        self._orig_single_action_space = self.single_action_space
        self.action_space = gym.spaces.MultiDiscrete([self.num_actions] * self.num_envs)

    # ---------------------------------------------------------------- scene and sensors
    @property
    def _default_sim_config(self) -> SimConfig:
        bounds = np.asarray(self.bundle.meta["bounds"])
        return SimConfig(spacing=float(np.linalg.norm(bounds[1, :2] - bounds[0, :2])) + 10.0,
                         sim_freq=20, control_freq=20)

    def _camera(self, uid: str, width: int, height: int) -> CameraConfig:
        return CameraConfig(uid, pose=sapien.Pose(), width=width, height=height,
                            fov=np.deg2rad(CAMERA_FOV_DEG), near=0.05, far=MAX_DEPTH + 5.0, mount=self.body,
                            shader_pack="default")

    @property
    def _default_sensor_configs(self):
        return [self._camera("rgbd", *self.sensor_size)]

    @property
    def _default_human_render_camera_configs(self):
        return [self._camera("render_camera", 256, 256)]

    def _load_scene(self, options: dict) -> None:
        self.scene_builder = BundleSceneBuilder(self, self.bundle)
        self.scene_builder.build()
        builder = self.scene.create_actor_builder()
        builder.add_sphere_collision(radius=0.05)
        builder.initial_pose = sapien.Pose([*self.navmap.cell_to_world(np.zeros(2)), self._eye_z])
        self.body = builder.build_kinematic(name="agent-body")
        self._nav = TorchNavMap(self.navmap, self.device)
        n = self.num_envs
        self._fields = FieldStack(self._nav, n)
        zeros = lambda dtype=torch.float32: torch.zeros(n, dtype=dtype, device=self.device)  # noqa: E731
        self._pos = torch.zeros((n, 2), device=self.device)
        self._yaw, self._d0, self._prev_d = zeros(), zeros(), zeros()
        self._path, self._collisions, self._reward = zeros(), zeros(), zeros()
        self._goal_idx, self._n_goals = zeros(torch.long), zeros(torch.long)
        self._episode_idx = zeros(torch.long)
        self._stopped = zeros(torch.bool)
        self._d_final = zeros()
        self._all_envs = torch.arange(n, device=self.device)
        self._cpu: CpuStepper | None = None  # the CPU backend holds one env: step it on scalars
        if self.device.type == "cpu" and n == 1:
            self._cpu = CpuStepper(self._nav, self._fields, {k: getattr(self, f"_{k}") for k in STATE_KEYS},
                                     self.stop_action, self._eye_z, SLACK_REWARD, SUCCESS_REWARD)

    def _load_lighting(self, options: dict) -> None:
        """The scene builder already added the bundle's lights."""

    @property
    def _eye_z(self) -> float:
        return float(self.navmap.floor_z + CAMERA_HEIGHT)

    def _get_obs_agent(self) -> dict:
        return {}

    def get_state_dict(self) -> dict:
        return self.scene.get_sim_state()

    # ---------------------------------------------------------------- episodes
    def reset(self, seed=None, options=None):
        if seed is not None:
            self._pick_rng = np.random.default_rng(int(np.atleast_1d(seed)[0]))
        return super().reset(seed=seed, options=options)

    def _distance_field(self, goal_xy: np.ndarray) -> np.ndarray:
        key = tuple(int(v) for v in self.navmap.world_to_cell(goal_xy))
        if key not in self._field_cache:
            self._field_cache[key] = DistanceField(self.navmap, goal_xy).field
            if len(self._field_cache) > FIELD_CACHE:
                self._field_cache.popitem(last=False)
        self._field_cache.move_to_end(key)
        return self._field_cache[key]

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict) -> None:
        idx = [int(i) for i in env_idx.tolist()]
        chosen = options.get("episode_index")
        if chosen is None:
            chosen = self._pick_rng.integers(0, len(self.episodes), size=len(idx)).tolist()
        if len(chosen) != len(idx):
            raise TaskError(f"episode_index has {len(chosen)} entries for {len(idx)} envs being reset")
        for env, k in zip(idx, chosen, strict=True):
            if not 0 <= int(k) < len(self.episodes):
                raise TaskError(f"episode index {k} out of range (0..{len(self.episodes) - 1})")
            ep = self.episodes[int(k)]
            goals = checked_goal_sequence(self.goal_provider, ep.start_xy, ep.goal_xy)
            goals = np.concatenate([self._nav.snap(goals[:-1]), goals[-1:]])
            self._fields.set(env, goals, [self._distance_field(g) for g in goals])
            self._n_goals[env] = len(goals)
            self._episode_idx[env] = int(k)
            self._pos[env] = torch.as_tensor(ep.start_xy, dtype=torch.float32)
            self._yaw[env] = float(ep.start_yaw)
        e = env_idx.to(self.device)
        self._goal_idx[e] = 0
        self._path[e] = 0.0
        self._collisions[e] = 0.0
        self._reward[e] = 0.0
        self._stopped[e] = False
        d = self._fields.distance(self._pos, torch.stack([self._goal_idx, self._n_goals - 1], dim=-1))
        self._prev_d[e] = d[e, 0]
        self._d0[e] = d[e, 1]
        self._d_final[:] = d[:, 1]  # in place: the CPU stepper holds a view
        self._update_eval()
        self._set_body_pose(e)

    def _set_body_pose(self, env_idx: torch.Tensor) -> None:
        """Place the camera body at the agents' positions and yaws (a sapien pose straight from numpy on the CPU)."""
        if self._cpu is not None:
            self.body.set_pose(self._cpu.body_pose())
            return
        yaw = self._yaw[env_idx]
        p = torch.cat([self._pos[env_idx], torch.full_like(yaw[:, None], self._eye_z)], dim=-1)
        q = torch.stack([torch.cos(yaw / 2), 0 * yaw, 0 * yaw, torch.sin(yaw / 2)], dim=-1)
        self.body.set_pose(Pose.create_from_pq(p, q))

    # ---------------------------------------------------------------- stepping
    def _step_action(self, action) -> torch.Tensor | None:
        """Kinematic motion on the navmap; no physics step (nothing in the scene is dynamic)."""
        if action is None:
            return None
        action = self._check_action(action)
        if self._cpu is not None:
            self._cpu.step(action.item())
            self._set_body_pose(self._all_envs)
            return action
        old = self._pos.clone()
        new_pos, self._yaw, collided = move(self._nav, self._pos, self._yaw, action)
        self._pos = new_pos
        self._path += (new_pos - old).norm(dim=-1)
        self._collisions += collided.float()
        self._stopped |= action == STOP
        last = self._n_goals - 1
        nxt = torch.minimum(self._goal_idx + 1, last)
        d_cur, d_next, self._d_final = self._fields.distance(
            self._pos, torch.stack([self._goal_idx, nxt, last], dim=-1)).unbind(-1)
        final = self._goal_idx == last
        reached = d_cur < metrics.SUCCESS_DISTANCE
        success = final & reached & (self._stopped if self.stop_action else torch.ones_like(reached))
        self._reward = self._prev_d - d_cur + SLACK_REWARD + SUCCESS_REWARD * success.float()
        advance = reached & ~final
        self._goal_idx = self._goal_idx + advance.long()
        self._prev_d = torch.where(advance, d_next, d_cur)
        self._set_body_pose(self._all_envs)
        self._update_eval()
        return action

    def _check_action(self, action) -> torch.Tensor:
        """Actions as a long tensor (N,) on the env's device; non-integer, miscounted or unknown ones raise."""
        a = torch.as_tensor(action, device=self.device)
        cpu = self._cpu is not None
        v = a.numpy() if cpu else a  # numpy on the CPU: the same tests at a fraction of the cost
        if a.dtype.is_floating_point and not bool((v == v.round()).all()):
            raise TaskError(f"actions must be integers, got {a.tolist()}")
        v = v.reshape(-1).astype(np.int64) if cpu else v.long().reshape(-1)
        if v.shape[0] != self.num_envs:
            raise TaskError(f"expected {self.num_envs} actions, got {v.shape[0]} ({v.tolist()})")
        if bool(((v < 0) | (v >= self.num_actions)).any()):
            raise TaskError(
                f"action out of range in {v.tolist()}: valid actions are 0..{self.num_actions - 1} "
                f"(0 forward, 1 left, 2 right{', 3 stop' if self.stop_action else ''})"
            )
        return torch.from_numpy(v) if cpu else v

    def _update_eval(self) -> None:
        """Metrics of the current state (habitat-lab definitions), kept for ``evaluate`` (GPU backend)."""
        if self._cpu is not None:  # the CPU stepper evaluates its state on demand
            return
        success = metrics.success(self._d_final, self._stopped if self.stop_action else None) > 0
        s = success.float()
        self._eval = {
            "success": success,
            "fail": self._stopped & ~success if self.stop_action else torch.zeros_like(success),
            "spl": metrics.spl(s, self._d0, self._path),
            "softspl": metrics.softspl(self._d_final, self._d0, self._path),
            "distance_to_goal": self._d_final,
            "path_length": self._path,
            "collisions": self._collisions,
            "geodesic_distance": self._d0,
            "goal_index": self._goal_idx,
            "episode_index": self._episode_idx,
            "positions": self._pos,
            "yaw": self._yaw,
        }

    def evaluate(self) -> dict:
        if self._cpu is not None:
            return self._cpu.evaluation()
        return {k: v.clone() for k, v in self._eval.items()}

    def compute_dense_reward(self, obs, action, info) -> torch.Tensor:
        return self._reward.clone()

    # ---------------------------------------------------------------- observations
    def _pointgoal_heading(self) -> tuple[torch.Tensor, torch.Tensor]:
        if self._cpu is not None:
            return self._cpu.pointgoal_heading()
        env = torch.arange(self.num_envs, device=self.device)
        vec = self._fields.goals[env, self._goal_idx] - self._pos
        rho = vec.norm(dim=-1)
        phi = torch.remainder(torch.atan2(vec[:, 1], vec[:, 0]) - self._yaw + np.pi, 2 * np.pi) - np.pi
        return torch.stack([rho, phi], dim=-1), self._yaw[:, None].clone()

    @staticmethod
    def _frames_torch(cam, rgb: bool, depth: bool) -> dict:
        """Batched GPU pictures -> uint8 rgb and metric depth (-z of the Position picture, sky = max)."""
        pics = cam.get_obs(rgb=rgb, depth=False, position=depth, segmentation=False,
                           apply_texture_transforms=False)
        out = {}
        if rgb:
            out["rgb"] = (pics["Color"][..., :3].clamp(0, 1) * 255 + 0.5).to(torch.uint8)
        if depth:
            pos = pics["Position"]
            sky = pos[..., 3:4] >= 1.0  # nothing hit
            d = torch.where(sky, torch.full_like(pos[..., 2:3], MAX_DEPTH), -pos[..., 2:3])
            out["depth"] = d.clamp(0.0, MAX_DEPTH).float()
        return out

    def get_obs(self, info: dict | None = None, unflattened: bool = False) -> dict:
        """``rgb`` uint8 (N,H,W,3), ``depth`` float32 m (N,H,W,1), ``pointgoal`` (N,2), ``heading`` (N,1)."""
        if self._obs_mode == "none":
            return {}
        pointgoal, heading = self._pointgoal_heading()
        obs = {}
        visual = self.obs_mode_struct.visual
        if visual.rgb or visual.depth:
            self.scene.update_render(update_sensors=True, update_human_render_cameras=False)
            cam = self._sensors["rgbd"]
            cam.capture()
            if self.gpu_sim_enabled or self.backend.render_backend == "sapien_cuda":
                obs.update(self._frames_torch(cam, visual.rgb, visual.depth))
            else:  # CPU renderer: numpy pictures, converted exactly as scene_import's BundleViewer does
                raw = cam.camera._render_cameras[0]
                frame = picture_to_frame(raw.get_picture("Color"), raw.get_picture("Position"), MAX_DEPTH)
                if visual.rgb:
                    obs["rgb"] = torch.from_numpy(frame.rgb)[None]
                if visual.depth:
                    obs["depth"] = torch.from_numpy(frame.depth)[None]
        obs["pointgoal"] = pointgoal
        obs["heading"] = heading
        return obs


@register_env("PointNavTL-v1", max_episode_steps=MAX_EPISODE_STEPS)
class PointNavTLEnv(PointNavEnv):
    """Transfer: train in ``scene`` (a quantico home), test in ``transfer_scene`` (a pleasant home).

    ``phase="train"`` plays the train scene, ``phase="transfer"`` the transfer scene; ``scene_pair`` has both.
    """

    def __init__(self, *args, scene: str = "quantico-0", transfer_scene: str = "pleasant-0",
                 phase: str = "train", **kwargs) -> None:
        if phase not in ("train", "transfer"):
            raise TaskError(f"unknown PointNavTL phase {phase!r}: use 'train' or 'transfer'")
        self.scene_pair = (scene, transfer_scene)
        self.phase = phase
        super().__init__(*args, scene=scene if phase == "train" else transfer_scene, **kwargs)
