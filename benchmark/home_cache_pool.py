"""A multi-home run's missing latent caches, built side by side: one child process a home, ``jobs`` at a time.

Each home's cache depends only on its scene, the shared VAE and the lattice, so ``benchmark study --jobs N``
builds N at once before its runs start (a cache build renders on one core). A child killed midway leaves its
finished chunks, and the next build of that home resumes from them, as a single build does.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from agents.perception.latent_cache import open_cache
from agents.perception.lattice import LatticeSpec
from benchmark.run_config import RunConfig
from benchmark.run_inputs import (
    HomeInputs,
    RunInputs,
    cache_is_built,
    home_cache_dir,
    report_cache_build,
    run_encoder,
)
from scene_import import SceneBundle


def missing_caches(inputs: RunInputs) -> list[HomeInputs]:
    """The homes of ``inputs`` whose latent cache for the run's VAE is not built yet."""
    return [h for h in inputs.homes if not cache_is_built(home_cache_dir(inputs, h))]


def _share_cores(workers: int) -> None:
    """(In each child.) Torch's threads: this machine's cores split between the ``workers`` children."""
    import torch

    torch.set_num_threads(max(1, (os.cpu_count() or 1) // workers))


def _build_one(cfg: RunConfig, root: Path, vae_file: Path, scene: str, folder: Path) -> None:
    """(In a child process.) Build home ``scene``'s cache in ``folder`` and say what it measured."""
    bundle = SceneBundle.load(scene, root)
    spec = LatticeSpec(float(cfg.preset.lattice_spacing))
    open_cache(bundle, vae_file, run_encoder(cfg, vae_file), spec, folder=folder)
    report_cache_build(folder, scene)


def build_home_caches(cfg: RunConfig, inputs: RunInputs, root: Path, jobs: int) -> int:
    """Build the missing home caches of a multi-home ``cfg``, ``jobs`` at a time; returns how many were built.

    With ``jobs`` 1 (or one home missing) this does nothing: the run builds its caches one by one itself."""
    todo = missing_caches(inputs)
    workers = min(jobs, len(todo))
    if workers < 2:
        return 0
    # spawn, not fork: a child must not inherit the parent's renderer or torch thread pools
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=spawn, initializer=_share_cores, initargs=(workers,)) as pool:
        futures = [
            pool.submit(_build_one, cfg, root, inputs.vae_file, h.bundle.name, home_cache_dir(inputs, h)) for h in todo
        ]
        for future in futures:
            future.result()  # a failed build raises here, naming its home's files
    return len(todo)
