"""``make_env``: a batched PointNav env over ``num_envs`` with auto-reset and per-episode metrics.

On CUDA it is one ManiSkill env on the GPU backend (``physx_cuda``, many sub-scenes); on the CPU,
where ManiSkill's ``physx_cpu`` holds one env, it steps ``num_envs`` env instances in one process.
Env ids are looked up in ManiSkill's registry (``@register_env``): every registered subclass of
``PointNavEnv`` is a PointNav task, ours and those of plugins (entry-point group ``astar_nav_bench.envs``).
"""

from __future__ import annotations

import torch
from mani_skill.utils.registration import REGISTERED_ENVS

from astarnav_core.registry import GROUPS, load_plugins
from scene_import import SceneBundle

from .actions import check_actions
from .episode_order import default_shuffle
from .errors import TaskError
from .goals import GoalProvider
from .lifecycle import METRIC_KEYS, NavBatchEnv
from .metric_plugins import plugin_metric_names
from .nav_core import NavCore
from .pointnav_env import PointNavEnv, resolve_episodes

__all__ = [
    "METRIC_KEYS",
    "PointNavVecEnv",
    "bundle_env",
    "check_actions",
    "env_class",
    "make_env",
    "pointnav_env_ids",
]


def pointnav_env_ids() -> list[str]:
    """The registered ManiSkill env ids that are PointNav tasks (plugins loaded first)."""
    load_plugins(GROUPS["envs"])
    return sorted(
        uid for uid, spec in REGISTERED_ENVS.items() if isinstance(spec.cls, type) and issubclass(spec.cls, PointNavEnv)
    )


def env_class(env_id: str) -> type[PointNavEnv]:
    """The class registered as ``env_id``; TaskError for an unknown id or a ManiSkill env that is not PointNav."""
    load_plugins(GROUPS["envs"])
    spec = REGISTERED_ENVS.get(env_id)
    if spec is None:
        raise TaskError(f"unknown env id {env_id!r}: use one of {', '.join(pointnav_env_ids())}")
    if not (isinstance(spec.cls, type) and issubclass(spec.cls, PointNavEnv)):
        raise TaskError(
            f"env id {env_id!r} is a ManiSkill env but not a PointNav task (a subclass of "
            f"tasks.PointNavEnv); PointNav ids: {', '.join(pointnav_env_ids())}"
        )
    return spec.cls


class PointNavVecEnv(NavBatchEnv):
    """Steps a list of ``PointNavEnv`` (one GPU env with N sub-scenes, or N CPU envs) as one batch of N; the
    episode lifecycle is ``tasks.lifecycle.NavBatchEnv``'s."""

    def __init__(self, envs: list[PointNavEnv], seed: int = 0, shuffle: bool = True) -> None:
        self.envs = envs
        self.sizes = [e.num_envs for e in envs]
        self.offsets = [sum(self.sizes[:k]) for k in range(len(envs))]
        self.num_envs = sum(self.sizes)
        first = envs[0]
        self.device = first.device
        self.num_actions = first.num_actions
        self.navmap = first.navmap
        self.bundle = first.bundle
        self.episodes = first.episodes
        self._init_lifecycle(len(self.episodes), shuffle, seed)
        self.deferred = len(envs) > 1  # N CPU envs: queue every env's picture, then read them all
        for env in envs:
            env.defer_pictures = self.deferred
        self._obs: list[dict] = [{} for _ in envs]  # each env's observation, pictures not yet read when deferred
        self._infos: list[dict] = [{} for _ in envs]  # each env's info of the last step

    def _advance(self, actions) -> tuple[torch.Tensor, torch.Tensor]:
        a = check_actions(actions, self.num_envs, self.num_actions)
        rewards, terms = [], []
        for k, (env, act) in enumerate(zip(self.envs, a.split(self.sizes), strict=True)):
            self._obs[k], rew, term, _, self._infos[k] = env.step(act.to(env.device))
            rewards.append(rew)
            terms.append(term)
        return torch.cat(rewards).float(), torch.cat(terms)

    def _start(self, envs: list[int], episodes: list[int], seed: int | None) -> None:
        for k, (env, lo) in enumerate(zip(self.envs, self.offsets, strict=True)):
            mine = [(e - lo, p) for e, p in zip(envs, episodes, strict=True) if lo <= e < lo + env.num_envs]
            if not mine:
                continue
            local, picks = [e for e, _ in mine], [p for _, p in mine]
            if seed is not None:  # every env: a full reset, seeded
                self._obs[k], _ = env.reset(seed=seed + k, options={"episode_index": picks})
                continue
            idx = torch.as_tensor(local, dtype=torch.long, device=env.device)
            new_obs, _ = env.reset(options={"env_idx": idx, "episode_index": picks})
            # (deferred: rgb/depth are not in obs yet; observe reads the reset's picture)
            done = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)
            done[idx] = True
            self._obs[k] = {key: torch.where(_expand(done, v), new_obs[key], v) for key, v in self._obs[k].items()}

    def _cores(self) -> list[NavCore]:
        return [env.core for env in self.envs]

    def _metrics(self) -> dict[str, torch.Tensor]:
        return _cat(self._infos, (*METRIC_KEYS, *plugin_metric_names(), "episode_index"))

    def observe(self) -> dict[str, torch.Tensor]:
        return _cat([env.read_pictures(o) for env, o in zip(self.envs, self._obs, strict=True)])

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _expand(mask: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return mask.reshape(-1, *([1] * (like.ndim - 1)))


def _cat(dicts: list[dict], keys: tuple[str, ...] | None = None) -> dict:
    """Concatenate the tensors of per-env dicts (only ``keys``, when given) along the batch dimension."""
    if len(dicts) == 1:
        return dicts[0]
    keys = keys or tuple(k for k, v in dicts[0].items() if isinstance(v, torch.Tensor))
    return {k: torch.cat([d[k] for d in dicts]) for k in keys}


def make_env(
    scene: str = "quantico-0",
    episodes=None,
    split: str = "train",
    num_envs: int = 1,
    sensor_width: int = 64,
    sensor_height: int = 64,
    goal_provider: GoalProvider | None = None,
    stop_action: bool = False,
    data_root=None,
    seed: int = 0,
    sim_backend: str = "auto",
    shuffle: bool | None = None,
    obs_mode: str = "rgb+depth",
    env_id: str = "PointNav-v1",
    **env_kwargs,
) -> PointNavVecEnv:
    """A batched PointNav env of the registered ``env_id`` (see ``docs/contracts.md``); ``shuffle`` defaults to
    True on the train split."""
    if num_envs < 1:
        raise TaskError(f"num_envs must be >= 1, got {num_envs}")
    cls = env_class(env_id)
    env_kwargs = {**REGISTERED_ENVS[env_id].default_kwargs, **env_kwargs}
    if sim_backend == "auto":
        sim_backend = "physx_cuda" if torch.cuda.is_available() and num_envs > 1 else "physx_cpu"
    eps = resolve_episodes(SceneBundle.load(cls.played_scene(scene, **env_kwargs), data_root), episodes, split, seed)
    render_backend = "gpu" if torch.cuda.is_available() else "cpu"
    common = dict(
        scene=scene,
        episodes=eps,
        split=split,
        data_root=data_root,
        goal_provider=goal_provider,
        stop_action=stop_action,
        sensor_width=sensor_width,
        sensor_height=sensor_height,
        obs_mode=obs_mode,
        render_backend=render_backend,
        episode_seed=seed,
        **env_kwargs,
    )
    if sim_backend.startswith("physx_cuda") or sim_backend == "gpu":
        envs = [cls(num_envs=num_envs, sim_backend=sim_backend, **common)]
    else:
        envs = [cls(num_envs=1, sim_backend=sim_backend, **common) for _ in range(num_envs)]
    return PointNavVecEnv(envs, seed=seed, shuffle=default_shuffle(split, shuffle))


def bundle_env(bundle: SceneBundle, data_root, episodes, size: int, **make_env_kwargs) -> PointNavVecEnv:
    """``make_env`` on a loaded ``bundle`` of ``data_root`` with square ``size`` px sensors (benchmarks, tests);
    the other arguments are ``make_env``'s (``split`` defaults to train)."""
    return make_env(
        scene=bundle.name,
        episodes=episodes,
        data_root=data_root,
        sensor_width=size,
        sensor_height=size,
        **make_env_kwargs,
    )
