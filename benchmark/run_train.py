"""A run's training: PPO-LSTM (rsl-rl's runner) on the batched env with the curriculum, resumed from the run's
last checkpoint or started from ``--init``, until the budget's iterations are done."""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from agents.policy import NavRunner, NavVecEnv, latest_checkpoint, train_cfg
from agents.policy.distributed import World
from agents.policy.inputs import get_input_profile
from agents.policy.vecenv import stage_number
from benchmark.run_config import RunConfig
from benchmark.run_inputs import RunInputs, training_env
from benchmark.rundir import open_train_log


@dataclass(frozen=True)
class TrainResult:
    """What training left: the last checkpoint and the counts metrics.json reports."""

    checkpoint: Path
    iterations: int  # PPO iterations done, over every session of the run
    steps: int
    episodes: int
    success_ema: float | None
    spl_ema: float | None
    curriculum: dict[str, Any]
    history: list[dict[str, Any]]
    wall_s: float  # training wall time over every session (the manifest's)
    home_episodes: tuple[int, ...] = ()  # a multi-home run's finished training episodes per home


def rl_train_cfg(cfg: RunConfig, num_actions: int) -> dict[str, Any]:
    """The plain dict rsl-rl's runner takes: the one place the typed config becomes a dict."""
    preset, profile = cfg.preset, get_input_profile(cfg.inputs)
    return train_cfg(
        num_actions,
        preset.num_steps_per_env,
        preset.save_interval,
        ppo=profile.ppo_settings(preset.ppo.for_rsl_rl()),
        run_name=cfg.name,
        inputs=profile.model_inputs(),
    )


def total_iterations(cfg: RunConfig, per_it: int, world_size: int) -> int:
    """PPO iterations of the budget: each takes ``per_it`` steps on every one of ``world_size`` ranks."""
    return max(1, math.ceil(cfg.budget / (per_it * world_size)))


def _progress_hook(bar: tqdm) -> Any:
    calls = [0]

    def hook(env: NavVecEnv) -> None:
        bar.update(env.num_envs * env.world_size)  # every rank steps in lockstep: the job's steps
        calls[0] += 1
        if calls[0] % 8 == 0:
            bar.set_postfix(
                ep=env.total_episodes,
                succ=f"{env.success_ema or 0:.2f}",
                spl=f"{env.spl_ema or 0:.2f}",
                stage=int(stage_number(env.curriculum)),
                refresh=False,
            )

    return hook


def train(
    run_dir: Path,
    cfg: RunConfig,
    inputs: RunInputs,
    root: Path,
    cache: Any,
    device: str,
    w: World,
    clock_start: float,
    rebuild_cache: bool = False,
) -> TrainResult:
    """Train rank ``w.rank``'s envs until the budget's iterations are done (none when a resumed run has them)."""
    preset = cfg.preset
    env = training_env(cfg, inputs, root, rebuild_cache, cache=cache, rank=w.rank)
    if preset.torch_threads:
        torch.set_num_threads(int(preset.torch_threads))
    per_it = env.num_envs * preset.num_steps_per_env  # one rank's steps per iteration
    total_its = total_iterations(cfg, per_it, w.size)
    bar = tqdm(
        total=total_its * per_it * w.size, desc=f"train {cfg.name}", unit="step", dynamic_ncols=True, disable=not w.main
    )
    vec = NavVecEnv(
        env,
        inputs.encoder,
        inputs.curriculum,
        env.max_episode_steps,
        on_step=_progress_hook(bar),
        seed=cfg.seed + w.rank,
        goal_encoding=get_input_profile(cfg.inputs).goal_encoding,
        clock_start=clock_start,
    )
    meta = {"preset": preset.name, "scene": inputs.bundle.name, "task": cfg.task, "nproc": w.size}
    if cfg.multi_home:
        meta["scenes"] = list(cfg.scenes)
    log = open_train_log(run_dir) if w.main else open(os.devnull, "w")  # the other ranks only train
    with log, contextlib.redirect_stdout(log):
        runner = NavRunner(vec, rl_train_cfg(cfg, env.num_actions), run_dir, device=device, meta=meta)
        last = latest_checkpoint(run_dir / "checkpoints")
        if last is not None:
            runner.load(last)  # continues at the iteration after the checkpoint's
        elif cfg.init:
            runner.load(cfg.init, resume=False)
        done = runner.current_learning_iteration  # iterations finished before this session
        bar.update(done * per_it * w.size)
        if total_its > done:
            runner.learn(total_its - done)
    bar.close()
    vec.close()
    return TrainResult(
        checkpoint=Path(runner.last_checkpoint),
        iterations=max(done, total_its),
        steps=vec.total_steps,
        episodes=vec.total_episodes,
        success_ema=vec.success_ema,
        spl_ema=vec.spl_ema,
        curriculum=inputs.curriculum.stage_info(),
        history=vec.history,
        wall_s=vec.wall_seconds(),
        home_episodes=tuple(vec.home_episodes),
    )
