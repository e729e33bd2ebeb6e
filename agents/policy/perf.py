"""End-to-end training speed: env steps/s of PPO-LSTM training (render + VAE encode + PPO update) against raw
SAPIEN rendering of the same scene and camera size, measured in one call.

``training_perf_rows()`` gives rows ``{"what", "size", "value", "unit"}`` for ``benchmark perf``: raw render
frames/s (one camera), training env steps/s with 8 envs (the ``cpu`` preset's shape: 64x64, 64 steps per env
per iteration, the paper's network) and their ratio (unit "x", target >= 0.5).
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from scene_import import SceneBundle, build_procedural
from scene_import.render_device import require_render_device
from scene_import.sapien_scene import BundleViewer

from .config import train_cfg
from .runner import NavRunner
from .vecenv import NavVecEnv

RATIO_TARGET = 0.5


def raw_render_fps(bundle: SceneBundle, size: int, frames: int, seed: int = 0) -> float:
    """Frames/s of one BundleViewer camera (RGB + depth) at ``size`` px, over free points of the home."""
    viewer = BundleViewer(bundle, size, size)
    pts = bundle.navmap.sample_free(np.random.default_rng(seed), 16, island=bundle.navmap.largest_island)
    viewer.view(pts[0], 0.0)  # warm-up: the first picture compiles shaders
    t = time.perf_counter()
    for k in range(frames):
        viewer.view(pts[k % len(pts)], 0.17 * k)
    return frames / (time.perf_counter() - t)


def training_sps(bundle: SceneBundle, data_root: Path, size: int, num_envs: int, steps_per_env: int,
                 iterations: int, seed: int = 0) -> float:
    """Env steps/s of NavRunner.learn (rollout with rendering and encoding, then the PPO update)."""
    from agents.perception import TwinEncoder, TwinVAE, make_config
    from curricula import make_curriculum
    from tasks import make_env, make_episodes

    torch.manual_seed(seed)
    curriculum = make_curriculum("swp10", bundle.navmap, scale=0.02)
    env = make_env(scene=bundle.name, episodes=make_episodes(bundle, "train", 32, seed=seed), split="train",
                   num_envs=num_envs, sensor_width=size, sensor_height=size, goal_provider=curriculum,
                   data_root=data_root, seed=seed, sim_backend="physx_cpu")
    encoder = TwinEncoder(TwinVAE(make_config("cpu")), seed=seed)  # same compute as a trained one
    vec = NavVecEnv(env, encoder, curriculum, env.max_episode_steps, seed=seed)
    cfg = train_cfg(env.num_actions, steps_per_env, save_interval=10**9,
                    ppo={"num_mini_batches": 4, "num_learning_epochs": 4})
    with contextlib.redirect_stdout(io.StringIO()):
        runner = NavRunner(vec, cfg, None)
        runner.learn(1)  # warm-up: first frames, allocations
        t = time.perf_counter()
        runner.learn(iterations)
    rate = iterations * steps_per_env * num_envs / (time.perf_counter() - t)
    vec.close()
    return rate


def training_perf_rows(scene: str | None = None, data_root: str | Path | None = None, size: int = 64,
                       num_envs: int = 8, steps_per_env: int = 64, iterations: int = 2,
                       frames: int = 300) -> list[dict]:
    """Raw render fps, end-to-end training steps/s and their ratio; builds a procedural home if no scene."""
    require_render_device()
    label = f"{size}x{size}"
    with tempfile.TemporaryDirectory(prefix="astarnav-trainperf-") as tmp:
        root = Path(data_root) if scene else Path(tmp)
        bundle = SceneBundle.load(scene, root) if scene else build_procedural("quantico", 0, data_root=root)
        with tqdm(total=2, desc="training perf", unit="run") as bar:
            raw = raw_render_fps(bundle, size, frames)
            bar.update(1)
            sps = training_sps(bundle, root, size, num_envs, steps_per_env, iterations)
            bar.update(1)
    return [
        {"what": "raw SAPIEN render (BundleViewer, RGB-D)", "size": label, "value": raw, "unit": "frames/s"},
        {"what": f"PPO-LSTM training, {num_envs} envs (render + encode + update)", "size": label,
         "value": sps, "unit": "steps/s"},
        {"what": "training / raw render", "size": label, "value": sps / raw, "unit": "x",
         "target": f">= {RATIO_TARGET}"},
    ]
