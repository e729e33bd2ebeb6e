"""A finished run's report: training curve, history, trajectories plot and ``metrics.json``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from agents.policy.history import write_history
from agents.policy.plots import plot_training_curve, plot_trajectories
from astarnav_core.atomic import write_json
from benchmark.calibrate import Calibration
from benchmark.machine import this_machine
from benchmark.projection import Projection
from benchmark.run_config import RunConfig
from benchmark.run_evaluate import RunEvaluation
from benchmark.run_inputs import RunInputs
from benchmark.run_reuse import reuse_note
from benchmark.run_train import TrainResult
from curricula import waypoints_at_test


def report(
    run_dir: Path,
    cfg: RunConfig,
    inputs: RunInputs,
    trained: TrainResult,
    evaluation: RunEvaluation,
    seconds: dict[str, float],
    clock_start: float,
    projection: Projection | None,
    calibration: Calibration | None,
    processes: int,
    device: str,
) -> dict[str, Any]:
    """Write the plots, ``history.csv`` and ``metrics.json``; returns the metrics. ``seconds`` holds the parts'
    wall times; ``total`` is counted from ``clock_start`` (the command's start) to the metrics' writing."""
    where = inputs.bundle.name if not cfg.multi_home else f"{len(cfg.scenes)} homes"
    title = f"{cfg.task} {cfg.curriculum} on {where} ({cfg.preset.name})"
    plot_training_curve(trained.history, run_dir / "training_curve.png", title)
    write_history(trained.history, run_dir / "history.csv")
    plot_trajectories(inputs.bundle.navmap, evaluation.result.trajectories, run_dir / "trajectories.png", title)
    metrics = {
        "test": evaluation.result.summary(),
        "test_waypoints": waypoints_at_test(cfg.curriculum),  # A* waypoints given at test time (WP-N)
        "test_episodes": evaluation.result.episodes,
        "train": {
            "iterations": trained.iterations,
            "steps": trained.steps,
            "episodes": trained.episodes,
            "success_ema": trained.success_ema,
            "spl_ema": trained.spl_ema,
            "curriculum": trained.curriculum,
            "processes": processes,
            "device": device,
        }
        | reuse_note(cfg),
        "checkpoint": str(trained.checkpoint),
        "seconds": seconds | {"total": time.time() - clock_start},
        "projection": projection.to_dict() if projection is not None else None,
        "calibration": calibration.to_dict() if calibration is not None else None,
        "leaderboard": evaluation.board,
        "machine": this_machine().to_dict(),  # CPU model, cores, GPU: what `benchmark report` names
    }
    if evaluation.homes:  # a multi-home run, or one tested elsewhere: each training home's test
        metrics["test_homes"] = {name: r.summary() for name, r in evaluation.homes.items()}
    if cfg.multi_home:  # and its training episodes per home
        counts = list(trained.home_episodes) + [0] * (len(cfg.scenes) - len(trained.home_episodes))
        metrics["train"]["episodes_per_home"] = dict(zip(cfg.scenes, counts, strict=True))
    write_json(run_dir / "metrics.json", metrics)
    return metrics
