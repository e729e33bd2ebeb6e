"""Planning a run once its scene and episodes exist: calibrate this machine, project the wall time, choose the
training observations (and, for ``--minutes``, the budget and curriculum scale), and say what the budget buys."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from agents.perception import dataset_dir, make_config
from agents.perception.latent_cache import cache_dir
from agents.perception.lattice import Lattice, LatticeSpec
from agents.policy import latest_checkpoint
from benchmark.calibrate import Calibration, calibrate
from benchmark.presets import ExperimentPreset
from benchmark.projection import Projection, Work, choose, project, scaled_preset, views_for
from benchmark.record import benchmark_for
from benchmark.run_config import RunConfig
from benchmark.run_inputs import run_curriculum
from benchmark.run_vae import run_vae_path, shared_vae_path, source_vae
from benchmark.rundir import run_path
from benchmark.schedule import plan_schedule
from scene_import import SceneBundle
from tasks import load_episodes

BASELINES = ("random", "oracle")  # the entries recorded beside a run's on a benchmark's first use


def announce_schedule(curriculum: Any, budget: int, preset: ExperimentPreset) -> None:
    """Print which curriculum stages the budget reaches (and warn when it cannot reach the final one)."""
    plan = plan_schedule(curriculum, budget, preset.steps_per_episode)
    for line in plan.lines(budget):
        tqdm.write(line)
    warning = plan.warning()
    if warning:
        tqdm.write(f"warning: {warning}")


def work_for(
    cfg: RunConfig,
    bundle: SceneBundle,
    root: Path,
    test_path: Path,
    rebuild_cache: bool,
    homes: Sequence[SceneBundle] = (),
) -> Work:
    """What is left to build and evaluate for ``cfg``: a VAE or latent cache on disk costs nothing. ``homes``: a
    multi-home run's (the first is ``bundle``): their shared VAE, every home's cache and test episodes."""
    preset = cfg.preset
    homes = list(homes) or [bundle]
    if len(homes) > 1:
        vae_file = shared_vae_path(root, preset, tuple(h.name for h in homes))
        folders = [cache_dir(vae_file) / h.name for h in homes]
    else:
        vae_file = run_vae_path(bundle, preset, source_vae(cfg.init))
        folders = [cache_dir(vae_file)]
    vae_missing = not vae_file.is_file()
    vae = make_config(preset.vae_preset, **preset.vae_overrides.given())
    poses = sum(
        Lattice(h.navmap, LatticeSpec(preset.lattice_spacing)).num_poses
        for h, folder in zip(homes, folders, strict=True)
        if vae_missing or rebuild_cache or not (folder / "cache.json").is_file()
    )
    uncollected = sum(not (dataset_dir(h, vae.width) / "manifest.json").is_file() for h in homes)
    available = len(load_episodes(test_path, bundle))
    episodes = min(preset.test_episodes, available)
    evaluations = len(homes)
    if benchmark_for(cfg.task, cfg.scene, cfg.env_id, root) is not None:
        suffix = "" if episodes == available else f"-{episodes}ep"
        evaluations += sum(not (root / "baselines" / f"{kind}{suffix}").is_dir() for kind in BASELINES)
    return Work(
        vae_views=views_for(vae.points) * (uncollected if len(homes) > 1 else 1) if vae_missing else 0,
        vae_iterations=vae.iterations if vae_missing else 0,
        cache_poses=poses,
        eval_steps=evaluations * episodes * preset.test_steps_per_episode,
        trained_steps=trained_steps(cfg, root),
    )


def trained_steps(cfg: RunConfig, root: Path) -> int:
    """The env steps the run's latest checkpoint holds (those of the run it reuses, ``--trained-by``): its
    iterations at the batch of the run's observations, at most the budget."""
    folder = Path(cfg.trained_by) if cfg.trained_by else run_path(root, cfg.name)
    last = latest_checkpoint(folder / "checkpoints")
    if last is None:
        return 0
    batch = cfg.preset.num_envs if cfg.obs == "cached" else cfg.preset.rendered_envs
    iterations = int(last.stem.removeprefix("model_")) + 1  # rsl-rl saves model_<it> once iteration it is done
    return min(cfg.budget, iterations * batch * cfg.preset.num_steps_per_env * cfg.nproc)


def calibration_line(cal: Calibration) -> str:
    """The measured rates, as the run prints them."""
    cache = ""
    if cal.sweep_views_per_s:
        cache = f"cache build {1 / (1 / cal.sweep_views_per_s + 1 / cal.encode_per_s):,.0f} poses/s, "
    return (
        f"calibrated in {cal.seconds:.1f} s: {cache}cached training {cal.cached_steps_per_s:,.0f} steps/s, "
        f"rendered env {cal.env_steps_per_s:,.0f} steps/s, encoder {cal.encode_per_s:,.0f} pairs/s"
    )


@dataclass
class RunPlanner:
    """``prepare_inputs``' planner for ``benchmark run``: it keeps the calibration and projection it made.

    ``choose_obs``: pick the cheaper observations (``--obs`` not given on a new run); ``minutes``: choose the
    budget that fits them."""

    root: Path
    clock_start: float
    choose_obs: bool = False
    minutes: float | None = None
    rebuild_cache: bool = False
    calibration: Calibration | None = field(default=None, init=False)
    projection: Projection | None = field(default=None, init=False)

    def __call__(
        self, cfg: RunConfig, bundle: SceneBundle, train_path: Path, test_path: Path, homes: Sequence[SceneBundle] = ()
    ) -> RunConfig:
        """Calibrate on ``bundle`` (a multi-home run's first home; ``homes``: all of them), choose and announce."""
        work = work_for(cfg, bundle, self.root, test_path, self.rebuild_cache, homes)
        views, vae = bool(work.vae_views or work.cache_poses), bool(work.vae_iterations)
        with torch.random.fork_rng():  # calibration draws random numbers: the run's own draws stay the same
            state = np.random.get_state()
            try:
                cal = calibrate(cfg.preset, bundle, train_path, cfg.curriculum, cfg.env_id, self.root, views, vae)
            finally:
                np.random.set_state(state)
        elapsed = time.time() - self.clock_start
        obs = None if self.choose_obs else cfg.obs
        chosen = choose(cal, cfg.preset, work, elapsed, budget=cfg.budget, minutes=self.minutes, obs=obs)
        changes: dict[str, Any] = {"obs": chosen.obs}
        if self.minutes is not None:
            scaled = scaled_preset(cfg.preset, chosen.budget)
            changes |= {"budget": chosen.budget, "preset": scaled, "minutes": self.minutes}
        planned = cfg.with_changes(**changes)
        self.calibration, self.projection = cal, chosen
        self.announce(planned, bundle, cal, work, elapsed)
        return planned

    def announce(self, cfg: RunConfig, bundle: SceneBundle, cal: Calibration, work: Work, elapsed: float) -> None:
        """What the budget buys on this machine, before the long parts start."""
        chosen = self.projection
        assert chosen is not None
        tqdm.write(calibration_line(cal))
        if self.minutes is not None:
            tqdm.write(
                f"--minutes {self.minutes:g} buys {cfg.budget:,} env steps on {cfg.obs} observations "
                f"(curriculum scale {cfg.preset.curriculum_scale:.3g})"
            )
        if self.choose_obs:
            other = "rendered" if chosen.obs == "cached" else "cached"
            alt = project(cal, cfg.preset, other, cfg.budget, work, elapsed)
            tqdm.write(
                f"training observations: {chosen.obs} (projected {chosen.total_s / 60:.1f} min) rather than "
                f"{other} ({alt.total_s / 60:.1f} min); --obs chooses"
            )
        announce_schedule(run_curriculum(cfg, bundle), cfg.budget, cfg.preset)
        for line in chosen.lines():
            tqdm.write(f"  {line}")
