"""What a run trains and tests on: scene, episode files, curriculum, the frozen VAE and the latent cache, each
built when missing; and the batched training env over them."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from agents.perception import TwinEncoder
from agents.perception.latent_cache import cache_dir, open_cache
from agents.perception.lattice import LatticeSpec
from agents.policy.cached_env import CachedPointNavEnv
from agents.policy.inputs import get_input_profile
from astarnav_core.errors import AstarNavError
from astarnav_core.paths import check_name, scenes_dir
from benchmark.home_costs import waypoint_bytes_per_home
from benchmark.presets import ExperimentPreset
from benchmark.record import test_episodes_path
from benchmark.run_config import RunConfig
from benchmark.run_vae import prepare_vae, source_vae
from curricula import make_curriculum
from scene_import import SceneBundle
from scene_import.families import build_family_scene, family_of
from tasks import bundle_env, load_episodes, make_episodes, save_episodes
from tasks.episodes import default_episodes_path
from tasks.home_mix import HomeMixEnv, envs_per_home

# called with the config, the scene and the train and test episode files once they exist, before the VAE and cache
# are built: it may change the config (the observations, the budget), e.g. after calibrating this machine
# (a multi-home run's planner is also given ``homes=``, every home's scene)
Planner = Callable[..., RunConfig]


@dataclass
class HomeInputs:
    """One home of a multi-home run: its scene, its own curriculum (goal provider) and its episode files."""

    bundle: SceneBundle
    curriculum: Any
    train_path: Path
    test_path: Path


@dataclass
class RunInputs:
    """What a run trains and tests on: scene, curriculum, episode files and the frozen VAE; a multi-home run's
    ``homes`` (the first is ``bundle``, ``train_path``, ``test_path``; ``curriculum`` then drives all of theirs)."""

    bundle: SceneBundle
    curriculum: Any
    train_path: Path
    test_path: Path
    vae_file: Path
    encoder: TwinEncoder
    homes: list[HomeInputs] = field(default_factory=list)


def prepare_scene(name: str, root: Path) -> SceneBundle:
    """Load scene ``name``; a missing ``<family>-<seed>`` scene of a registered family (``quantico-N``, ...) is
    built."""
    check_name(name)
    fam = family_of(name)
    if not (scenes_dir(root) / name).is_dir() and fam:
        return build_family_scene(*fam, data_root=root)
    return SceneBundle.load(name, root)


def prepare_episodes(bundle: SceneBundle, split: str, n: int, seed: int) -> Path:
    """The scene's ``split`` episode file, made (``n`` episodes) when missing."""
    path = default_episodes_path(bundle, split)
    if path.is_file():
        load_episodes(path, bundle)  # checks scene and navigability
        return path
    return save_episodes(path, make_episodes(bundle, split, n, seed=seed))


def run_curriculum(cfg: RunConfig, bundle: SceneBundle) -> Any:
    return make_curriculum(cfg.curriculum, bundle.navmap, scale=cfg.preset.curriculum_scale)


def prepare_inputs(
    cfg: RunConfig, root: Path, plan: Planner | None = None, rebuild: bool = False
) -> tuple[RunConfig, RunInputs]:
    """Scene, train and test episodes, curriculum and VAE of ``cfg``, each built when missing.

    Returns the config with the VAE path, scene hash and episode files (and whatever ``plan`` changed).
    ``benchmark study`` calls this once before its runs start in parallel, so that they share (and never race to
    build) one VAE and one set of files. ``rebuild``: train the VAE again even if it exists.
    """
    bundle = prepare_scene(cfg.scene, root)
    train_path, test_path = prepare_home_episodes(cfg, bundle, root)
    if plan is not None:
        cfg = plan(cfg, bundle, train_path, test_path)
    curriculum = run_curriculum(cfg, bundle)
    vae_file, encoder = prepare_vae(bundle, cfg.preset, source_vae(cfg.init), rebuild)  # TL: the source's, fine-tuned
    encoder = get_input_profile(cfg.inputs).encoder(encoder)  # sampled z or mu, as the profile says
    cfg = cfg.with_changes(
        vae=str(vae_file), scene_sha256=bundle.sha256, train_episodes=str(train_path), test_episodes=str(test_path)
    )
    return cfg, RunInputs(bundle, curriculum, train_path, test_path, vae_file, encoder)


def prepare_home_episodes(cfg: RunConfig, bundle: SceneBundle, root: Path) -> tuple[Path, Path]:
    """A home's train and test episode files, made when missing: the test file is the leaderboard benchmark's
    held-out one when the run counts for one there, else a test split of its own."""
    preset = cfg.preset
    train_path = prepare_episodes(bundle, "train", preset.train_episodes, cfg.seed)
    test_path = test_episodes_path(cfg.task, bundle.name, root, cfg.env_id) or prepare_episodes(
        bundle, "test", preset.test_episodes, cfg.seed
    )
    return train_path, test_path


def load_inputs(cfg: RunConfig, root: Path) -> RunInputs:
    """The inputs ``prepare_inputs`` made for ``cfg``, read back without building anything (the ranks of a
    distributed run other than 0, once rank 0 has prepared them)."""
    bundle = SceneBundle.load(cfg.scene, root)
    if bundle.sha256 != cfg.scene_sha256:
        raise AstarNavError(
            f"scene {bundle.name!r} changed while the run was being prepared "
            f"(sha256 {bundle.sha256[:12]}, the run's {str(cfg.scene_sha256)[:12]})"
        )
    vae_file = Path(str(cfg.vae))
    encoder = run_encoder(cfg, vae_file)
    train, test = Path(str(cfg.train_episodes)), Path(str(cfg.test_episodes))
    return RunInputs(bundle, run_curriculum(cfg, bundle), train, test, vae_file, encoder)


def run_encoder(cfg: RunConfig, vae_file: Path) -> TwinEncoder:
    """The run's frozen VAE read back from ``vae_file``: sampled z or its mean, as the run's inputs say."""
    return get_input_profile(cfg.inputs).encoder(TwinEncoder.load(vae_file, use_mu=cfg.preset.policy_use_mu))


def training_cache(
    cfg: RunConfig, inputs: RunInputs, rebuild: bool = False, readonly: bool = False, mmap: bool = False
) -> Any:
    """The run's latent cache: loaded, built when missing, refused (with the flag that rebuilds it) on mismatch;
    ``mmap``: memory-mapped rather than read; ``readonly``: memory-mapped, never built (the ranks of a distributed
    run, once rank 0 has it). A multi-home run's: one cache per home (a list), each under the shared VAE's cache
    folder in a folder of the home's name."""
    spec = LatticeSpec(float(cfg.preset.lattice_spacing))
    if inputs.homes:
        return [home_cache(inputs, h, spec, rebuild) for h in inputs.homes]
    return open_cache(
        inputs.bundle, inputs.vae_file, inputs.encoder, spec, rebuild=rebuild, readonly=readonly, mmap=mmap
    )


def home_cache_dir(inputs: RunInputs, home: HomeInputs) -> Path:
    """Where a home's latent cache of a multi-home run's VAE lives."""
    return cache_dir(inputs.vae_file) / home.bundle.name


def cache_is_built(folder: Path) -> bool:
    """Whether a latent cache folder holds a finished table (its ``cache.json`` is written last)."""
    return (folder / "cache.json").is_file()


def report_cache_build(folder: Path, home: str) -> None:
    """Print what building home ``home``'s cache in ``folder`` measured."""
    stats = json.loads((folder / "cache.json").read_text())["stats"]
    tqdm.write(
        f"home {home}: latent cache built in {stats['build_seconds']:.0f} s "
        f"({stats['poses']:,} poses, {stats['megabytes']:,.1f} MiB)"
    )


def home_cache(inputs: RunInputs, home: HomeInputs, spec: LatticeSpec, rebuild: bool) -> Any:
    """A home's latent cache, built when missing (or ``rebuild``); a build prints what it measured."""
    folder = home_cache_dir(inputs, home)
    fresh = rebuild or not cache_is_built(folder)
    cache = open_cache(home.bundle, inputs.vae_file, inputs.encoder, spec, rebuild, folder=folder)
    if fresh:
        report_cache_build(folder, home.bundle.name)
    return cache


def home_envs(cfg: RunConfig, inputs: RunInputs, caches: list[Any], seed: int) -> HomeMixEnv:
    """A multi-home run's training envs: env ``i`` in home ``i mod H``, each home a ``CachedPointNavEnv`` with its
    own navmap, goal fields, curriculum and episodes (every home's episode order seeded with ``seed``)."""
    counts = envs_per_home(cfg.preset.num_envs, len(inputs.homes))
    waypoint_bytes = waypoint_bytes_per_home(len(inputs.homes))
    return HomeMixEnv(
        [
            CachedPointNavEnv(
                h.bundle,
                load_episodes(h.train_path, h.bundle),
                cache,
                n,
                goal_provider=h.curriculum,
                seed=seed,
                waypoint_bytes=waypoint_bytes,
            )
            for h, cache, n in zip(inputs.homes, caches, counts, strict=True)
        ]
    )


def training_env(
    cfg: RunConfig, inputs: RunInputs, root: Path, rebuild_cache: bool = False, cache: Any = None, rank: int = 0
) -> Any:
    """The batched training env: cached latents (no rendering) or SAPIEN cameras, as ``cfg.obs`` says, its episodes
    truncated at the preset's ``train_episode_steps``; rank ``rank`` of a distributed run plays its own episode
    order (seed + rank)."""
    env = _training_env(cfg, inputs, root, rebuild_cache, cache, cfg.seed + rank)
    env.max_episode_steps = cfg.preset.train_episode_steps
    return env


def _training_env(cfg: RunConfig, inputs: RunInputs, root: Path, rebuild_cache: bool, cache: Any, seed: int) -> Any:
    preset = cfg.preset
    if inputs.homes:
        return home_envs(cfg, inputs, cache if cache is not None else training_cache(cfg, inputs, rebuild_cache), seed)
    if cfg.obs == "cached":
        return CachedPointNavEnv(
            inputs.bundle,
            load_episodes(inputs.train_path, inputs.bundle),
            cache if cache is not None else training_cache(cfg, inputs, rebuild_cache),
            preset.num_envs,
            goal_provider=inputs.curriculum,
            seed=seed,
        )
    return rendered_env(
        preset,
        inputs.bundle,
        inputs.train_path,
        "train",
        cfg.env_id,
        preset.rendered_envs,
        root,
        seed,
        inputs.curriculum,
    )


def rendered_env(
    preset: ExperimentPreset,
    bundle: SceneBundle,
    episodes: Path,
    split: str,
    env_id: str,
    num_envs: int,
    root: Path,
    seed: int,
    goal_provider: Any = None,
    shuffle: bool | None = None,
) -> Any:
    """The PointNav env ``env_id`` with SAPIEN cameras at the preset's resolution (training, evaluation and the
    calibration all make it here); ``shuffle`` None: shuffled on the train split."""
    return bundle_env(
        bundle,
        root,
        episodes,
        preset.sensor,
        split=split,
        env_id=env_id,
        num_envs=num_envs,
        goal_provider=goal_provider,
        seed=seed,
        shuffle=shuffle,
    )
