"""Experiment presets for ``benchmark run``: frozen dataclasses all the way down, one ``ExperimentPreset`` per size.

``smoke``: the whole pipeline in about 2 minutes (tests, first contact). ``cpu``: the default (64x64 VAE, latent
cache, 2.5M training steps, evaluation on 500 held-out episodes). ``paper``: the paper's sizes (192 px VAE,
~80k-episode curricula; its VAE alone is a GPU's job). ``paper-schedule``: the paper's curricula and budget with the
cpu preset's VAE. ``benchmark run`` projects each run's wall time on the machine at hand when it starts
(``benchmark.calibrate``); the presets hold sizes, never speeds.
The policy network is the paper's (FC512-tanh, FC256-tanh, LSTM256, FC256-tanh heads) in every preset, with the
paper's gamma 0.95, clip 0.1, GAE lambda 1.0 and Adam (``agents.policy.config.PAPER_PPO``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from astarnav_core.errors import AstarNavError

EPISODE_STEPS = 500  # the tasks' episode limit (tasks.lifecycle.MAX_EPISODE_STEPS; Habitat's and the paper's)

# Training observations: "cached" reads the VAE posterior of each pose from a latent cache built once per VAE
# (agents.perception.latent_cache; no rendering while training), "rendered" renders and encodes every step.
# Evaluation always renders.
OBS_MODES = ("cached", "rendered")


class PresetError(AstarNavError):
    """A preset (built in, or read back from a run's config.json) that is unknown or malformed."""


@dataclass(frozen=True)
class PPOSettings:
    """rsl-rl PPO settings on top of the paper's (``agents.policy.config.PAPER_PPO``).

    rsl-rl's default adaptive schedule raises the learning rate x1.5 whenever the KL measured at the start of a
    mini-batch is below desired_kl / 2, which with 2-4 mini-batches per update is almost always: the rate hits its
    1e-2 cap within ~30 updates and the categorical policy collapses (to turning in place) before it learns to use
    the pointgoal. A fixed 3e-4 (Habitat's PPO uses 2.5e-4) and a slightly larger entropy bonus keep it exploring.
    """

    num_mini_batches: int
    num_learning_epochs: int
    schedule: str = "fixed"
    learning_rate: float = 3e-4
    entropy_coef: float = 0.03

    def for_rsl_rl(self) -> dict[str, Any]:
        """The plain dict rsl-rl's runner config takes (its ``algorithm`` block)."""
        return asdict(self)


@dataclass(frozen=True)
class VAEOverrides:
    """Settings of the preset's VAE that differ from its ``agents.perception`` preset (None: the VAE preset's)."""

    width: int | None = None
    iterations: int | None = None
    points: int | None = None
    checkpoint_every: int | None = None

    def given(self) -> dict[str, int]:
        """Only the overridden settings, as ``agents.perception.make_config`` takes them."""
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass(frozen=True)
class ExperimentPreset:
    """The sizes of one experiment.

    ``policy_use_mu``: the policy reads the VAE posterior mean. Sampled z (the paper) adds fresh N(0, sigma) noise
    to every latent at every step; with the short cpu-size VAE trainings most dims have sigma ~ 1, so 256 of the
    policy's 260 inputs are per-step noise that hides the 4 goal/heading inputs at these step budgets (None: the
    VAE checkpoint's own setting, as runs made before this setting read it).
    ``num_envs`` is the cached path's batch, ``rendered_envs`` the rendered path's (each rendered env is a SAPIEN
    scene). ``steps_per_episode`` is the mean training episode length over a whole run of the preset: it turns the
    step budget into the curriculum's episode counts when the schedule is announced.
    ``test_steps_per_episode``: the smoke policy barely trains and plays its test episodes to the 500-step limit;
    a trained policy's greedy test episodes are about as long as its late training episodes.
    ``train_episode_steps``: the training episodes' step limit; 500 (the test's, Habitat's and the paper's) but for
    the smoke preset, whose 256 steps per env would otherwise end no episode.
    """

    name: str
    sensor: int  # px of the rendered square views (the VAE's width)
    vae_preset: str  # agents.perception.config.VAE_PRESETS name
    vae_overrides: VAEOverrides
    vae_name: str  # the VAE checkpoint's file name under the scene
    obs: str  # OBS_MODES
    lattice_spacing: float  # m between latent-cache nodes
    train_episodes: int
    test_episodes: int
    num_envs: int  # cached training batch
    rendered_envs: int  # rendered training batch
    eval_envs: int
    num_steps_per_env: int
    budget: int  # env steps
    save_interval: int
    curriculum_scale: float
    steps_per_episode: int
    test_steps_per_episode: int  # mean greedy test episode length (it projects the evaluation's wall time)
    train_episode_steps: int  # a training episode is truncated after this many steps (the test's limit is 500)
    ppo: PPOSettings
    policy_use_mu: bool | None
    torch_threads: int | None

    def __post_init__(self) -> None:
        if self.obs not in OBS_MODES:
            raise PresetError(f"preset {self.name!r}: obs {self.obs!r} is not one of {', '.join(OBS_MODES)}")
        sizes = ("sensor", "train_episodes", "test_episodes", "num_envs", "rendered_envs", "eval_envs")
        for key in (
            *sizes,
            "num_steps_per_env",
            "budget",
            "save_interval",
            "steps_per_episode",
            "test_steps_per_episode",
            "train_episode_steps",
        ):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise PresetError(f"preset {self.name!r}: {key} must be a whole number >= 1, got {value!r}")
        if not (self.lattice_spacing > 0 and self.curriculum_scale > 0):
            raise PresetError(f"preset {self.name!r}: lattice_spacing and curriculum_scale must be > 0")

    def to_dict(self) -> dict[str, Any]:
        """The preset as a run's config.json holds it."""
        return asdict(self) | {"vae_overrides": self.vae_overrides.given()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ExperimentPreset:
        """A preset read back from config.json; a missing or unknown setting is refused, named."""
        names = {f.name for f in fields(cls)}
        missing, unknown = sorted(names - set(d)), sorted(set(d) - names)
        if missing or unknown:
            raise PresetError(
                f"preset {d.get('name')!r} in config.json: missing {missing or 'nothing'}, unknown {unknown or 'none'}"
            )
        try:
            nested = {"vae_overrides": VAEOverrides(**d["vae_overrides"]), "ppo": PPOSettings(**d["ppo"])}
        except TypeError as exc:
            raise PresetError(f"preset {d.get('name')!r} in config.json: {exc}") from None
        return cls(**(d | nested))


SMOKE = ExperimentPreset(
    name="smoke",
    sensor=32,
    vae_preset="cpu",
    vae_overrides=VAEOverrides(width=32, iterations=40, points=16, checkpoint_every=40),
    vae_name="smoke",
    obs="cached",
    lattice_spacing=1.0,
    train_episodes=64,
    test_episodes=2,
    num_envs=8,
    rendered_envs=4,
    eval_envs=2,
    num_steps_per_env=32,
    budget=2048,
    save_interval=4,
    curriculum_scale=0.0001,  # every SWP-10 stage within the first 8 of its 32 episodes
    steps_per_episode=64,
    test_steps_per_episode=500,
    train_episode_steps=64,  # 8 envs x 256 steps: 4 episodes each, so the curriculum and its curve are exercised
    ppo=PPOSettings(num_mini_batches=2, num_learning_epochs=2),
    policy_use_mu=True,
    torch_threads=1,
)
CPU = ExperimentPreset(
    name="cpu",
    sensor=64,
    vae_preset="cpu",
    vae_overrides=VAEOverrides(),
    vae_name="cpu",
    obs="cached",
    lattice_spacing=0.1,
    train_episodes=2000,
    test_episodes=500,
    num_envs=64,
    rendered_envs=32,  # `python bench/rendered_path.py`: 8 envs 0.48x raw render, 16 0.54-0.61x, 32 0.64x
    eval_envs=8,
    num_steps_per_env=64,
    budget=2_500_000,
    save_interval=20,
    curriculum_scale=0.25,
    steps_per_episode=72,
    test_steps_per_episode=72,
    train_episode_steps=EPISODE_STEPS,
    ppo=PPOSettings(num_mini_batches=2, num_learning_epochs=4),
    policy_use_mu=True,
    torch_threads=1,
)
PAPER = ExperimentPreset(
    name="paper",
    sensor=192,
    vae_preset="paper",
    vae_overrides=VAEOverrides(),
    vae_name="paper",
    obs="cached",
    lattice_spacing=0.1,
    train_episodes=10_000,
    test_episodes=500,
    num_envs=64,
    rendered_envs=16,
    eval_envs=8,
    num_steps_per_env=128,
    budget=15_000_000,
    save_interval=50,
    curriculum_scale=1.0,
    steps_per_episode=100,
    test_steps_per_episode=100,
    train_episode_steps=EPISODE_STEPS,
    ppo=PPOSettings(num_mini_batches=4, num_learning_epochs=4),
    policy_use_mu=False,
    torch_threads=None,
)
# the paper's curriculum schedule and budget (SWP-10 plays plain PointNav from episode 80 000; 15M steps) at the cpu
# preset's 64 px views and VAE, whose latent cache it shares
PAPER_SCHEDULE = replace(CPU, name="paper-schedule", budget=15_000_000, curriculum_scale=1.0, save_interval=50)

EXPERIMENT_PRESETS: dict[str, ExperimentPreset] = {p.name: p for p in (SMOKE, CPU, PAPER, PAPER_SCHEDULE)}


PRESET_OPTIONS = ("lattice_spacing", "curriculum_scale")  # preset numbers `benchmark run` and `study` options set


def option_flag(key: str) -> str:
    """The command-line option of a setting: ``lattice_spacing`` -> ``--lattice-spacing``."""
    return "--" + key.replace("_", "-")


def get_preset(name: str) -> ExperimentPreset:
    """Preset ``name``; unknown names list the valid ones."""
    if name not in EXPERIMENT_PRESETS:
        raise PresetError(f"unknown preset {name!r}; presets: {', '.join(EXPERIMENT_PRESETS)}")
    return EXPERIMENT_PRESETS[name]
