"""A run's settings: one frozen, validated ``RunConfig``, saved as ``runs/NAME/config.json`` and read back with an
explicit migration for the files older versions wrote.

Version 2 adds ``config_version``, ``inputs`` and ``minutes`` and drops the preset's measured speeds (a run
projects its wall time from a calibration on the machine at hand). A file without ``config_version`` is
version 1 and is migrated by ``migrate_v1``, which applies the defaults the version-1 code applied when it read
one (runs made before the latent cache trained on rendered frames, before env ids on PointNav-v1, before
``--nproc`` with one process). Version 3 adds ``scenes`` (the homes a run trains in, ``scene`` the first;
``migrate_v2``: the one ``scene``) and ``homes`` (a multi-home run's prepared files per home). Version 4 adds
the preset's ``train_episode_steps`` (``migrate_v3``: 500, the limit every earlier run trained with). ``trained_by``
(``--trained-by``) is optional: a file without it reused no other run's training.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from agents.policy.inputs import DEFAULT_PROFILE, get_input_profile
from astarnav_core import seeds
from astarnav_core.atomic import write_json
from astarnav_core.errors import AstarNavError
from astarnav_core.paths import check_name
from benchmark.presets import EPISODE_STEPS, OBS_MODES, ExperimentPreset
from leaderboard.held_out import check_trainable

CONFIG_VERSION = 4
TASKS = {"pointnav": "quantico-0", "pointnav_tl": "pleasant-0"}  # task -> default scene
DEFAULT_ENV_ID = "PointNav-v1"


class RunConfigError(AstarNavError):
    """A run config (given on the command line, or read from config.json) that cannot be used."""


def check_seed(seed: Any) -> int:
    """A seed numpy and torch both take (``astarnav_core.seeds``), refused as the ``--seed`` option it came from."""
    try:
        return seeds.check_seed(seed)
    except seeds.SeedError:
        raise RunConfigError(f"--seed {seed}: a seed is a whole number from 0 to {seeds.SEED_MAX}") from None


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides a run's results, and the files its preparation made (None until prepared)."""

    name: str
    task: str
    curriculum: str
    scene: str
    seed: int
    env_id: str
    budget: int  # env steps of all processes together
    preset: ExperimentPreset
    obs: str  # OBS_MODES
    init: str | None = None  # the checkpoint a fine-tuned run starts from
    nproc: int = 1
    inputs: str = DEFAULT_PROFILE  # an input profile (agents.policy.inputs, ``--inputs``)
    minutes: float | None = None  # ``--minutes``: the wall time the budget was chosen to fit
    scenes: tuple[str, ...] = ()  # the homes trained in, ``scene`` first (empty: ``scene`` alone)
    benchmark: str = ""  # ``--benchmark``: the leaderboard benchmark the run is tested on ("": its home's own)
    trained_by: str | None = None  # ``--trained-by``: the finished run folder whose training this run reuses
    config_version: int = CONFIG_VERSION
    vae: str | None = None
    scene_sha256: str | None = None
    train_episodes: str | None = None
    test_episodes: str | None = None
    # a multi-home run's prepared files, one dict per home in ``scenes`` order: scene, sha256, train_episodes,
    # test_episodes (None until prepared, and for one home, whose files are the fields above)
    homes: tuple[dict[str, str], ...] | None = None

    def __post_init__(self) -> None:
        check_name(self.name, "run name")
        check_name(self.scene, "scene name")
        scenes = tuple(self.scenes) or (self.scene,)
        object.__setattr__(self, "scenes", scenes)
        for home in scenes:
            check_name(home, "scene name")
        if scenes[0] != self.scene or len(set(scenes)) != len(scenes):
            raise RunConfigError(f"scenes {list(scenes)}: distinct homes, the first the run's scene {self.scene!r}")
        check_trainable(scenes)  # a home a benchmark holds out is refused for every run, new or resumed
        if self.homes is not None:
            object.__setattr__(self, "homes", tuple(dict(h) for h in self.homes))
            if [h.get("scene") for h in self.homes] != list(scenes):
                raise RunConfigError(f"homes {[h.get('scene') for h in self.homes]} are not the scenes {list(scenes)}")
        if self.task not in TASKS:
            raise RunConfigError(f"unknown task {self.task!r}; tasks: {', '.join(TASKS)}")
        check_seed(self.seed)
        if isinstance(self.budget, bool) or not isinstance(self.budget, int) or self.budget < 1:
            raise RunConfigError(f"--budget {self.budget!r}: a budget is a whole number of env steps >= 1")
        if self.obs not in OBS_MODES:
            raise RunConfigError(f"unknown --obs {self.obs!r}; choose from {', '.join(OBS_MODES)}")
        get_input_profile(self.inputs)  # an unknown name lists the known ones
        if isinstance(self.nproc, bool) or not isinstance(self.nproc, int) or self.nproc < 1:
            raise RunConfigError(f"nproc {self.nproc!r}: a whole number >= 1")
        if self.config_version != CONFIG_VERSION:
            raise RunConfigError(f"config_version {self.config_version!r}: this version writes {CONFIG_VERSION}")

    def settings(self) -> dict[str, Any]:
        """The settings by option name (``--resume`` and ``benchmark study`` check them)."""
        return {
            "task": self.task,
            "curriculum": self.curriculum,
            "preset": self.preset.name,
            "seed": self.seed,
            "scene": self.scene,
            "name": self.name,
            "obs": self.obs,
            "env_id": self.env_id,
            "budget": self.budget,
            "nproc": self.nproc,
            "inputs": self.inputs,
            "scenes": list(self.scenes),
            "benchmark": self.benchmark,
        }

    def same_run(self, saved: RunConfig, obs_chosen: bool = False) -> bool:
        """Whether ``saved`` (a run folder's config) is the run this new config asks for: every setting the
        command decides (the process count aside; the observation mode too when ``obs_chosen``: a new run's
        preparation picks it)."""

        def decided(cfg: RunConfig) -> dict[str, Any]:
            out = cfg.settings() | {"preset": cfg.preset.to_dict(), "init": cfg.init, "trained_by": cfg.trained_by}
            out.pop("nproc")
            if obs_chosen:
                out.pop("obs")
            return out

        return self.minutes is None and decided(self) == decided(saved)

    @property
    def multi_home(self) -> bool:
        """Whether the run trains in more than one home."""
        return len(self.scenes) > 1

    def to_dict(self) -> dict[str, Any]:
        """config.json's contents."""
        homes = [dict(h) for h in self.homes] if self.homes is not None else None
        return asdict(self) | {"preset": self.preset.to_dict(), "scenes": list(self.scenes), "homes": homes}

    def save(self, path: Path) -> None:
        write_json(path, self.to_dict())

    def with_changes(self, **changes: Any) -> RunConfig:
        """A copy with ``changes`` (validated again)."""
        return replace(self, **changes)

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "config.json") -> RunConfig:
        """A config of the current version, read back; older versions go through ``migrate``."""
        d = migrate(d, source)
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise RunConfigError(f"{source}: unknown settings {unknown}")
        try:
            return cls(**(d | {"preset": ExperimentPreset.from_dict(d["preset"])}))
        except (KeyError, TypeError) as exc:
            raise RunConfigError(f"{source}: not a run config ({exc})") from None


def migrate_v1(d: dict[str, Any]) -> dict[str, Any]:
    """A version-1 config.json (no ``config_version``) as version 2, with the defaults the version-1 code applied
    when it read one: ``obs`` rendered, ``env_id`` PointNav-v1, ``nproc`` 1, the preset's ``obs`` rendered and its
    ``policy_use_mu`` / ``torch_threads`` None (the VAE's own, torch's own); the preset's new
    ``test_steps_per_episode`` (it only projects wall time) is its ``steps_per_episode``. The preset's measured speeds
    (``expected_sps``, ``expected_minutes``) are dropped: version 2 calibrates on the machine at hand."""
    preset = {k: v for k, v in dict(d.get("preset") or {}).items() if k not in ("expected_sps", "expected_minutes")}
    preset.setdefault("obs", "rendered")
    preset.setdefault("policy_use_mu", None)
    preset.setdefault("torch_threads", None)
    preset.setdefault("test_steps_per_episode", preset.get("steps_per_episode"))
    out = {**d, "preset": preset}
    out["obs"] = d.get("obs") or "rendered"
    out["env_id"] = d.get("env_id") or DEFAULT_ENV_ID
    out["nproc"] = int(d.get("nproc") or 1)
    return out | {"config_version": 2, "inputs": "default", "minutes": None}


def migrate_v2(d: dict[str, Any]) -> dict[str, Any]:
    """A version-2 config.json as version 3: every version-2 run trained in its one ``scene``."""
    return {**d, "scenes": [d.get("scene")], "homes": None, "config_version": 3}


def migrate_v3(d: dict[str, Any]) -> dict[str, Any]:
    """A version-3 config.json as version 4: every version-3 run's training episodes ended at 500 steps."""
    preset = {"train_episode_steps": EPISODE_STEPS} | dict(d.get("preset") or {})
    return {**d, "preset": preset, "config_version": 4}


MIGRATIONS = {1: migrate_v1, 2: migrate_v2, 3: migrate_v3}  # version -> the function that lifts it one version


def migrate(d: dict[str, Any], source: str = "config.json") -> dict[str, Any]:
    """``d`` lifted, one version at a time, to ``CONFIG_VERSION``; a newer or unknown version is refused."""
    if not isinstance(d, dict):
        raise RunConfigError(f"{source}: not a run config (a JSON object)")
    version = d.get("config_version", 1)
    while version != CONFIG_VERSION:
        if version not in MIGRATIONS:
            raise RunConfigError(
                f"{source}: config_version {version!r} is not one this version reads (1-{CONFIG_VERSION})"
            )
        d = MIGRATIONS[version](d)
        version = d["config_version"]
    return d


def load_run_config(path: Path) -> RunConfig:
    """``config.json`` of a run folder, migrated to the current version (the file itself is left as it is)."""
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise RunConfigError(f"run config {path} cannot be read: {exc}") from None
    return RunConfig.from_dict(d, str(path))
