"""Where the rendered training path's time goes: env stepping (pictures read one by one or queued), encoding,
and whole PPO training, at 8, 16 and 32 envs (``--envs``), measured in one run.

    .venv/bin/python bench/rendered_path.py [--steps 160] [--envs 8,16,32]

Prints a Markdown table: steps/s of the bare batched env (random actions) with each env's picture read as soon as
it is taken against every picture queued first (``PointNavEnv.defer_pictures``), and of PPO-LSTM training on the
queued env (render + VAE encode + update), each as a ratio to one camera's raw render rate.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from agents.policy.perf import CPU_PPO, _nav_vecenv, learner_sps, random_encoder
from scene_import import build_procedural
from tasks import bundle_env, make_episodes
from tasks.perf import raw_render_fps


def env_sps(env, steps: int, seed: int = 0) -> float:
    """Random-action steps/s of a batched env (after one warm-up step)."""
    g = torch.Generator().manual_seed(seed)
    env.reset(seed=seed)
    env.step(torch.randint(0, env.num_actions, (env.num_envs,), generator=g))
    t = time.perf_counter()
    for _ in range(steps):
        env.step(torch.randint(0, env.num_actions, (env.num_envs,), generator=g))
    return steps * env.num_envs / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=160, help="vector steps per env measurement")
    ap.add_argument("--envs", default="8,16,32", help="comma-separated numbers of rendered envs")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="astarnav-rendered-") as tmp:
        root = Path(tmp)
        bundle = build_procedural("quantico", 0, data_root=root)
        episodes = make_episodes(bundle, "train", 64, seed=0)
        encoder = random_encoder(root / "vae.safetensors")
        raw = raw_render_fps(bundle, 64, 300, np.random.default_rng(0))
        rows.append(("raw render, one camera", "-", raw, 1.0))

        def make(n: int, curriculum=None):
            return bundle_env(bundle, root, episodes, 64, num_envs=n, goal_provider=curriculum, sim_backend="physx_cpu")

        for n in (int(x) for x in args.envs.split(",")):
            env = make(n)
            queued = env_sps(env, args.steps)
            for e in env.envs:
                e.defer_pictures = False
            env.deferred = False
            one_by_one = env_sps(env, args.steps)
            env.close()
            rows.append((f"env, {n} envs, pictures read one by one", n, one_by_one, one_by_one / raw))
            rows.append((f"env, {n} envs, pictures queued then read", n, queued, queued / raw))
            vec = _nav_vecenv(bundle, lambda c, n=n: make(n, c), encoder)
            sps = learner_sps(vec, 64, 1, CPU_PPO)
            vec.close()
            rows.append((f"training, {n} rendered envs (render+encode+PPO)", n, sps, sps / raw))
    print(f"torch threads: {torch.get_num_threads()}\n")
    print("| what | envs | steps/s | x raw render |\n|---|---|---|---|")
    for what, n, v, r in rows:
        print(f"| {what} | {n} | {v:.0f} | {r:.2f} |")


if __name__ == "__main__":
    main()
