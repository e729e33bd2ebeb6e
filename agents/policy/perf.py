"""Training speed, measured in one call: raw rendering, the learner alone, rendered and cached training.

``training_perf_rows()`` gives rows ``{"key", "what", "size", "value", "unit"[, "target"]}`` for ``benchmark perf``:

- ``raw_render_fps``: one SAPIEN camera (``BundleViewer``), RGB-D at 64x64, frames/s;
- ``learner_only_sps``: rsl-rl PPO with the paper's shared-trunk network and the cpu preset's PPO shape on a
  VecEnv of random observations (no env at all), env steps/s;
- ``training_rendered_sps``: PPO-LSTM on the cpu preset's batch of rendered envs (render + VAE encode + update);
- ``training_cached_sps``: PPO-LSTM on the cpu preset's batch of cached-latent envs (lookup + update);
- ``cache_build_pps``: latent-cache build rate (render + encode), poses/s;
- the ratios of the two training rates to ``raw_render_fps`` (targets: cached >= 4x, rendered >= 0.6x).

The VAE is randomly initialised (the same compute as a trained one); the cache is built for real on a coarse
lattice (``CACHE_SPACING``), since a lookup costs the same whatever the spacing.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict
from tqdm import tqdm

from scene_import import SceneBundle, build_procedural
from scene_import.render_device import require_render_device
from tasks.perf import raw_render_fps

from .config import train_cfg
from .runner import NavRunner
from .vecenv import NavVecEnv

CACHED_TARGET, RENDERED_TARGET = 4.0, 0.6  # x raw render rate
CACHE_SPACING = 0.4  # m: the perf cache's lattice (the presets use 0.1)
CPU_PPO = {"num_mini_batches": 2, "num_learning_epochs": 4}  # the cpu preset's shape (benchmark.presets)
CPU_RENDERED_ENVS = 32  # the cpu preset's rendered training batch (benchmark.presets)


class RandomObsVecEnv(VecEnv):
    """A VecEnv with no env: random observations and rewards, a few dones; what the learner alone costs."""

    def __init__(self, num_envs: int, obs_dim: int = 260, seed: int = 0) -> None:
        self.num_envs, self.num_actions, self.max_episode_length = num_envs, 1, 500
        self.device, self.cfg = "cpu", {}
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.generator = torch.Generator().manual_seed(seed)
        self.obs_dim = obs_dim
        self._obs = self._draw()

    def _draw(self) -> TensorDict:
        return TensorDict(
            {"policy": torch.randn(self.num_envs, self.obs_dim, generator=self.generator)}, batch_size=[self.num_envs]
        )

    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        self._obs = self._draw()
        dones = (torch.rand(self.num_envs, generator=self.generator) < 0.01).long()
        return (
            self._obs,
            torch.randn(self.num_envs, generator=self.generator),
            dones,
            {"time_outs": torch.zeros(self.num_envs)},
        )


def learner_sps(env: Any, steps_per_env: int, iterations: int, ppo: dict[str, Any]) -> float:
    """Env steps/s of ``NavRunner.learn`` on ``env`` (after one warm-up iteration)."""
    cfg = train_cfg(3, steps_per_env, save_interval=10**9, ppo=ppo)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = NavRunner(env, cfg, None)
        runner.learn(1)  # warm-up: first frames, allocations
        t = time.perf_counter()
        runner.learn(iterations)
    return iterations * steps_per_env * env.num_envs / (time.perf_counter() - t)


def _nav_vecenv(bundle: SceneBundle, make: Callable[[Any], Any], encoder: Any, seed: int = 0) -> NavVecEnv:
    from curricula import make_curriculum

    curriculum = make_curriculum("swp10", bundle.navmap, scale=0.02)
    env = make(curriculum)
    return NavVecEnv(env, encoder, curriculum, env.max_episode_steps, seed=seed)


def random_encoder(vae_file: Path, size: int = 64, seed: int = 0, device: str = "cpu") -> Any:
    """A randomly initialised cpu-preset twin VAE written to ``vae_file`` and loaded as the encoder giving mu: the
    same compute as a trained one, for speed measurements."""
    from agents.perception import TwinEncoder, TwinVAE, make_config, save_checkpoint

    torch.manual_seed(seed)
    save_checkpoint(vae_file, TwinVAE(make_config("cpu", width=size)))
    return TwinEncoder.load(vae_file, use_mu=True, device=device)


def training_perf_rows(
    scene: str | None = None,
    data_root: str | Path | None = None,
    size: int = 64,
    rendered_envs: int = CPU_RENDERED_ENVS,
    cached_envs: int = 64,
    steps_per_env: int = 64,
    iterations: int = 2,
    frames: int = 300,
    seed: int = 0,
) -> list[dict]:
    """The rows above; builds a procedural home (and a coarse cache of a random VAE) in a temporary folder."""
    from agents.perception.latent_cache import open_cache
    from agents.perception.lattice import LatticeSpec
    from tasks import bundle_env, make_episodes

    from .cached_env import CachedPointNavEnv

    require_render_device()
    label = f"{size}x{size}"
    torch.manual_seed(seed)
    with tempfile.TemporaryDirectory(prefix="astarnav-trainperf-") as tmp:
        root = Path(data_root) if scene else Path(tmp)
        bundle = SceneBundle.load(scene, root) if scene else build_procedural("quantico", 0, data_root=root)
        episodes = make_episodes(bundle, "train", 64, seed=seed)
        vae_file = Path(tmp) / "perf-vae.safetensors"
        encoder = random_encoder(vae_file, size, seed)
        with tqdm(total=5, desc="training perf", unit="run") as bar:
            raw = raw_render_fps(bundle, size, frames, np.random.default_rng(seed))
            bar.update(1)
            learner = learner_sps(RandomObsVecEnv(cached_envs, seed=seed), steps_per_env, iterations, CPU_PPO)
            bar.update(1)
            rendered_env = _nav_vecenv(
                bundle,
                lambda c: bundle_env(
                    bundle,
                    root,
                    episodes,
                    size,
                    num_envs=rendered_envs,
                    goal_provider=c,
                    seed=seed,
                    sim_backend="physx_cpu",
                ),
                encoder,
            )
            rendered = learner_sps(rendered_env, steps_per_env, 1, CPU_PPO)
            rendered_env.close()
            bar.update(1)
            t = time.perf_counter()
            cache = open_cache(bundle, vae_file, encoder, LatticeSpec(CACHE_SPACING), progress=False)
            build = cache.lattice.num_poses / (time.perf_counter() - t)
            bar.update(1)
            cached_env = _nav_vecenv(
                bundle,
                lambda c: CachedPointNavEnv(bundle, episodes, cache, cached_envs, goal_provider=c, seed=seed),
                encoder,
            )
            cached = learner_sps(cached_env, steps_per_env, iterations, CPU_PPO)
            bar.update(1)
    shape = f"{steps_per_env} steps/env, {CPU_PPO['num_learning_epochs']} epochs x {CPU_PPO['num_mini_batches']} mb"
    return [
        {
            "key": "raw_render_fps",
            "what": "raw SAPIEN render (BundleViewer, RGB-D)",
            "size": label,
            "value": raw,
            "unit": "frames/s",
        },
        {
            "key": "learner_only_sps",
            "what": f"PPO alone (shared trunk), {cached_envs} envs, no env",
            "size": shape,
            "value": learner,
            "unit": "steps/s",
        },
        {
            "key": "training_rendered_sps",
            "what": f"training, {rendered_envs} rendered envs (render+encode+PPO)",
            "size": label,
            "value": rendered,
            "unit": "steps/s",
        },
        {
            "key": "training_cached_sps",
            "what": f"training, {cached_envs} cached envs (lookup+PPO)",
            "size": label,
            "value": cached,
            "unit": "steps/s",
        },
        {
            "key": "cache_build_pps",
            "what": "latent cache build (render 36 headings + encode)",
            "size": label,
            "value": build,
            "unit": "poses/s",
        },
        {
            "key": "rendered_over_raw",
            "what": "rendered training / raw render",
            "size": label,
            "value": rendered / raw,
            "unit": "x",
            "target": f">= {RENDERED_TARGET}",
        },
        {
            "key": "cached_over_raw",
            "what": "cached training / raw render",
            "size": label,
            "value": cached / raw,
            "unit": "x",
            "target": f">= {CACHED_TARGET}",
        },
    ]
