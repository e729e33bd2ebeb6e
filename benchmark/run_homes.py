"""What a multi-home run (``benchmark run --scenes``) trains and tests on: every home's scene and episode files, its
cost (latent cache, goal fields) checked against this machine's memory and printed, one curriculum per home driven
by the episode count over all homes, and the one VAE trained on the union of the homes' views.

A home that cannot be loaded or built is named; nothing of the run folder is written before all of this is done.
"""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from agents.perception import make_config
from agents.perception.latent_cache import cache_dir
from agents.policy.inputs import get_input_profile
from astarnav_core.errors import AstarNavError
from benchmark.home_costs import HomeCost, available_memory, check_fits, home_cost
from benchmark.run_config import RunConfig
from benchmark.run_inputs import (
    HomeInputs,
    Planner,
    RunInputs,
    cache_is_built,
    prepare_home_episodes,
    prepare_scene,
    run_curriculum,
)
from benchmark.run_vae import prepare_shared_vae, shared_vae_path
from curricula.homes import HomeCurricula
from scene_import import SceneBundle
from tasks.home_mix import envs_per_home


class HomeError(AstarNavError):
    """A home of a multi-home run that cannot be loaded or built."""


def load_home(name: str, root: Path) -> SceneBundle:
    """Home ``name``, built when it is a missing ``FAMILY-N``; any failure names the home."""
    try:
        return prepare_scene(name, root)
    except AstarNavError as exc:
        raise HomeError(f"home {name}: {exc}") from None
    except Exception as exc:  # a family builder that fails on this seed: the home is what the user can change
        raise HomeError(
            f"home {name} cannot be built ({type(exc).__name__}: {exc}); leave it out of --scenes"
        ) from None


def home_costs(cfg: RunConfig, bundles: list[SceneBundle], root: Path, rebuild: bool) -> list[HomeCost]:
    """Each home's latent cache and goal-field memory for ``cfg`` (a cache on disk for the run's VAE: built)."""
    preset = cfg.preset
    vae = shared_vae_path(root, preset, cfg.scenes)
    nz = make_config(preset.vae_preset, **preset.vae_overrides.given()).nz
    counts = envs_per_home(preset.num_envs, len(bundles))
    return [
        home_cost(
            b,
            preset.lattice_spacing,
            nz,
            preset.train_episodes,
            n,
            len(bundles),
            cache_built=vae.is_file() and not rebuild and cache_is_built(cache_dir(vae) / b.name),
        )
        for b, n in zip(bundles, counts, strict=True)
    ]


def announce_costs(costs: list[HomeCost], poses_per_s: float | None, available: int) -> None:
    """Print what each home costs and what all of them take of this machine's memory."""
    for cost in costs:
        tqdm.write(cost.line(poses_per_s))
    need = sum(c.total_bytes for c in costs)
    tqdm.write(
        f"{len(costs)} homes: {need / 2**30:.2f} GiB of latent caches and goal fields "
        f"({available / 2**30:.1f} GiB available)"
    )


def prepare_homes(
    cfg: RunConfig, root: Path, plan: Planner | None = None, rebuild: bool = False, rebuild_cache: bool = False
) -> tuple[RunConfig, RunInputs]:
    """Scenes, episodes, costs, curricula and shared VAE of a multi-home ``cfg``, each built when missing.

    ``plan`` (a ``RunPlanner``) calibrates on the first home and is told every home's cache work. Returns the
    config with the VAE, the first home's files and every home's (``homes``)."""
    bundles = [load_home(name, root) for name in cfg.scenes]
    files = [prepare_home_episodes(cfg, b, root) for b in bundles]
    costs = home_costs(cfg, bundles, root, rebuild or rebuild_cache)
    available = available_memory()
    check_fits(costs, available)
    if plan is not None:
        cfg = plan(cfg, bundles[0], *files[0], homes=bundles)
    calibration = getattr(plan, "calibration", None)
    rate = None
    if calibration is not None and calibration.sweep_views_per_s:
        rate = 1 / (1 / calibration.sweep_views_per_s + 1 / calibration.encode_per_s)
    announce_costs(costs, rate, available)
    homes = [
        HomeInputs(b, run_curriculum(cfg, b), train, test) for b, (train, test) in zip(bundles, files, strict=True)
    ]
    vae_file, encoder = prepare_shared_vae(bundles, root, cfg.preset, rebuild)
    encoder = get_input_profile(cfg.inputs).encoder(encoder)
    first = homes[0]
    recorded = tuple(
        {
            "scene": h.bundle.name,
            "sha256": h.bundle.sha256,
            "train_episodes": str(h.train_path),
            "test_episodes": str(h.test_path),
        }
        for h in homes
    )
    cfg = cfg.with_changes(
        vae=str(vae_file),
        scene_sha256=first.bundle.sha256,
        train_episodes=str(first.train_path),
        test_episodes=str(first.test_path),
        homes=recorded,
    )
    curriculum = HomeCurricula([h.curriculum for h in homes])
    return cfg, RunInputs(first.bundle, curriculum, first.train_path, first.test_path, vae_file, encoder, homes)
