"""A run's projected wall time on this machine, from its calibration (``benchmark.calibrate``) and the work the
preset sets: VAE views and iterations, latent-cache poses, training steps, evaluation steps.

The same costs choose the training observations (latent cache or rendering, whichever finishes the budget
sooner, cache build included) and, for ``--minutes M``, the budget that fits M minutes; the curriculum then
scales with the budget as the preset scales it (the same share of the budget in each stage).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from agents.perception.config import VIEWS_PER_POINT
from benchmark.calibrate import Calibration
from benchmark.presets import OBS_MODES, ExperimentPreset
from benchmark.schedule import BudgetTooSmall, format_minutes


@dataclass(frozen=True)
class Work:
    """What a run still has to do before and after training (zero for what is already built)."""

    vae_views: int  # views to render for the VAE (0: the VAE exists)
    vae_iterations: int
    cache_poses: int  # latent-cache poses to build (0: built, or not needed)
    eval_steps: int  # env steps of the evaluations (the run's, and any baselines beside it)
    trained_steps: int = 0  # env steps its checkpoints already hold (a resumed run, or the run it reuses)


@dataclass(frozen=True)
class Projection:
    """Projected seconds per part (VAE, latent cache, training, evaluation) for ``budget`` steps on ``obs``."""

    obs: str
    budget: int
    seconds: dict[str, float]
    elapsed_s: float  # spent before the projection (scene, episodes, calibration)

    @property
    def total_s(self) -> float:
        return self.elapsed_s + sum(self.seconds.values())

    def lines(self) -> list[str]:
        parts = ", ".join(f"{k} {format_minutes(v / 60)}" for k, v in self.seconds.items() if v > 0)
        return [f"projected wall time on this machine: {format_minutes(self.total_s / 60)} ({parts})"]

    def to_dict(self) -> dict[str, object]:
        out = {"obs": self.obs, "budget": self.budget, "elapsed_s": round(self.elapsed_s, 1)}
        return out | {"seconds": {k: round(v, 1) for k, v in self.seconds.items()}, "total_s": round(self.total_s, 1)}


def _per_rendered_step(cal: Calibration) -> float:
    """Seconds of one rendered training step: render, encode (at the training batch), act and learn."""
    return 1.0 / cal.env_steps_per_s + 1.0 / cal.encode_per_s + 1.0 / cal.cached_steps_per_s


def train_seconds(cal: Calibration, preset: ExperimentPreset, obs: str, budget: int) -> float:
    """Training ``budget`` steps: the cached path's measured rate, or rendering + encoding + the same update; and
    the starts of the episodes the budget plays."""
    starts = budget / preset.steps_per_episode * cal.episode_start_s
    if obs == "cached":
        return starts + budget / cal.cached_steps_per_s
    setup = cal.env_setup_s * preset.rendered_envs / preset.eval_envs
    return setup + starts + budget * _per_rendered_step(cal)


def fixed_seconds(cal: Calibration, preset: ExperimentPreset, obs: str, work: Work) -> dict[str, float]:
    """The parts besides training: VAE (views + iterations), latent cache (cached path only), evaluation."""
    vae = cache = 0.0
    if work.vae_views or work.vae_iterations:  # the collection's viewer, its views, the training steps
        vae = cal.scene_setup_s + work.vae_views / cal.views_per_s + work.vae_iterations * cal.vae_iteration_s
    if obs == "cached" and work.cache_poses:
        cache = cal.scene_setup_s + work.cache_poses * (1.0 / cal.sweep_views_per_s + 1.0 / cal.encode_per_s)
    calls = work.eval_steps / preset.eval_envs  # batched steps: one encoder and one actor call each
    evaluation = (
        cal.env_setup_s + work.eval_steps / cal.env_steps_per_s + calls * (cal.encode_step_s + cal.policy_step_s)
    )
    return {"VAE": vae, "latent cache": cache, "evaluation": evaluation}


def project(
    cal: Calibration, preset: ExperimentPreset, obs: str, budget: int, work: Work, elapsed_s: float
) -> Projection:
    """The projection of ``budget`` training steps on ``obs``."""
    fixed = fixed_seconds(cal, preset, obs, work)
    seconds = {"VAE": fixed["VAE"], "latent cache": fixed["latent cache"]}
    left = budget - work.trained_steps  # a resumed run trains what its checkpoints do not hold
    training = train_seconds(cal, preset, obs, left) if left > 0 else 0.0
    seconds |= {"training": training, "evaluation": fixed["evaluation"]}
    return Projection(obs, budget, seconds, elapsed_s)


def budget_for(cal: Calibration, preset: ExperimentPreset, obs: str, minutes: float, work: Work, elapsed: float) -> int:
    """The largest budget (a whole number of PPO iterations) whose projection on ``obs`` fits ``minutes``."""
    left = minutes * 60 - elapsed - sum(fixed_seconds(cal, preset, obs, work).values())
    per_step = train_seconds(cal, preset, obs, 2) - train_seconds(cal, preset, obs, 1)
    left -= train_seconds(cal, preset, obs, 0)  # the rendered envs' setup
    batch = preset.num_envs if obs == "cached" else preset.rendered_envs
    per_it = batch * preset.num_steps_per_env
    return max(0, int(left / per_step) // per_it * per_it)


def choose(
    cal: Calibration,
    preset: ExperimentPreset,
    work: Work,
    elapsed_s: float,
    budget: int | None = None,
    minutes: float | None = None,
    obs: str | None = None,
) -> Projection:
    """The projection to run: ``obs`` (or, when None, the faster of the two) for ``budget`` steps, or for the
    largest budget that fits ``minutes``. Raises BudgetTooSmall when ``minutes`` cannot fit one iteration."""
    modes = [obs] if obs else list(OBS_MODES)
    if minutes is None:
        options = [project(cal, preset, m, int(budget or preset.budget), work, elapsed_s) for m in modes]
        return min(options, key=lambda p: p.total_s)
    fits = [(budget_for(cal, preset, m, minutes, work, elapsed_s), m) for m in modes]
    best, mode = max(fits)
    if best < 1:
        floor = min(project(cal, preset, m, 0, work, elapsed_s).total_s / 60 for m in modes)  # all but training
        raise BudgetTooSmall(
            f"--minutes {minutes:g}: the VAE, latent cache and evaluation alone are projected at "
            f"{format_minutes(floor)} on this machine; give more minutes, or --budget STEPS"
        )
    return project(cal, preset, mode, best, work, elapsed_s)


def scaled_preset(preset: ExperimentPreset, budget: int) -> ExperimentPreset:
    """``preset`` with its curriculum scaled to ``budget`` as the preset scales it to its own budget."""
    return replace(preset, curriculum_scale=preset.curriculum_scale * budget / preset.budget)


def views_for(points: int) -> int:
    return points * VIEWS_PER_POINT
