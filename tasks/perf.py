"""Speed of the PointNav env against raw SAPIEN rendering of the same scene and camera.

``env_perf_rows()`` gives rows ``{"what", "size", "value", "unit"}`` for ``benchmark perf``: raw render
frames/s (RGB + Position, one camera), env steps/s with 1 env and with 8 envs in one process, and the
ratio env / raw (target >= 0.7).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from scene_import import SceneBundle, build_procedural
from scene_import.render_device import require_render_device
from scene_import.sapien_scene import BundleViewer

from .episodes import make_episodes
from .vector import bundle_env

SIZES = (64, 128)


def raw_render_fps(bundle: SceneBundle, size: int, frames: int, rng: np.random.Generator) -> float:
    """Frames/s of one BundleViewer camera (RGB + depth) at ``size`` px, over free points of the home."""
    viewer = BundleViewer(bundle, size, size)
    pts = bundle.navmap.sample_free(rng, 16, island=bundle.navmap.largest_island)
    viewer.view(pts[0], 0.0)  # warm-up (first picture compiles shaders)
    t = time.perf_counter()
    for k in range(frames):
        viewer.view(pts[k % len(pts)], 0.17 * k)
    return frames / (time.perf_counter() - t)


def _env_sps(bundle: SceneBundle, data_root: Path, size: int, num_envs: int, steps: int, episodes) -> float:
    env = bundle_env(bundle, data_root, episodes, size, num_envs=num_envs, sim_backend="physx_cpu", seed=0)
    gen = torch.Generator().manual_seed(0)
    env.reset()
    env.step(torch.zeros(num_envs, dtype=torch.long))
    t = time.perf_counter()
    for _ in range(steps):
        env.step(torch.randint(0, env.num_actions, (num_envs,), generator=gen))
    rate = steps * num_envs / (time.perf_counter() - t)
    env.close()
    return rate


def env_perf_rows(
    scene: str | None = None, data_root: str | Path | None = None, steps: int = 300, sizes: tuple[int, ...] = SIZES
) -> list[dict]:
    """Measure raw render fps and env steps/s (1 and 8 envs) at each size; builds a home if no scene."""
    require_render_device()
    with tempfile.TemporaryDirectory(prefix="astarnav-perf-") as tmp:
        root = Path(data_root) if scene else Path(tmp)
        bundle = SceneBundle.load(scene, root) if scene else build_procedural("quantico", 0, data_root=root)
        episodes = make_episodes(bundle, "val", 32, seed=0)
        rng = np.random.default_rng(0)
        rows: list[dict] = []
        jobs = [(s, what) for s in sizes for what in ("raw", 1, 8)]
        for size, what in tqdm(jobs, desc="tasks perf", unit="run"):
            label = f"{size}x{size}"
            if what == "raw":
                raw = raw_render_fps(bundle, size, steps, rng)
                rows.append(
                    {"what": "raw SAPIEN render (RGB + Position)", "size": label, "value": raw, "unit": "frames/s"}
                )
                continue
            sps = _env_sps(bundle, root, size, what, max(steps // what, 20), episodes)
            rows.append(
                {
                    "what": f"PointNav env steps, {what} env{'s' if what > 1 else ''} in one process",
                    "size": label,
                    "value": sps,
                    "unit": "steps/s",
                }
            )
            rows.append({"what": f"PointNav env ({what}) / raw render", "size": label, "value": sps / raw, "unit": "x"})
        return rows
