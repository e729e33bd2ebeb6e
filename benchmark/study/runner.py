"""Run a study's grid: shared inputs prepared once, then one ``benchmark run`` process per (curriculum, seed).

Runs go out as child processes (``--jobs`` at a time), each logging to ``studies/NAME/logs/RUN.log``. A finished
run (its ``metrics.json`` written) is reused; a started one is continued with ``--resume``. Children die with
the study (Linux parent-death signal), so a killed study leaves runs that the next call resumes. A new run
whose twin (``.twins``: the same training, tested on another benchmark) has finished reuses its training; so
does a started one, its partial training dropped (it repeats the twin's bit for bit). A cell whose twin is being
trained waits for it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from astarnav_core.errors import AstarNavError
from astarnav_core.lifeline import arm_parent_death_signal
from benchmark.presets import PRESET_OPTIONS, ExperimentPreset, get_preset, option_flag
from benchmark.run_config import DEFAULT_ENV_ID, RunConfig, load_run_config
from benchmark.run_reuse import check_same_training
from benchmark.rundir import run_path, started
from benchmark.scene_spec import scenes_option

from .spec import Cell, StudyError, StudySpec, cell_benchmark, study_dir
from .twins import find_twin, run_settings

POLL_S = 1.0
TWIN_POLL_S = 60.0  # how often the cells waiting for their twins look again
TICK_S = 300.0  # how often ``on_tick`` is called while runs go


@dataclass
class RunCell:
    """A study cell and what its run folder holds: ``done``, ``resume`` or ``new`` (``init``: a run to start
    from); ``restart``: a run to drop and start again (from its finished twin's training, with ``trained_by``)."""

    cell: Cell
    name: str
    status: str
    init: str | None = None
    trained_by: Path | None = None  # a finished twin whose training the run reuses (``.twins``)

    @property
    def label(self) -> str:
        return f"{self.cell.label}/s{self.cell.seed}"


def classify(spec: StudySpec, root: Path, cell: Cell, init: str | None = None) -> RunCell:
    """Whether the cell's run is finished, to be resumed or to be started; a run of other settings is refused."""
    name = spec.run_name(cell)
    run_dir = run_path(root, name)
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        if run_dir.exists() and started(run_dir):
            raise StudyError(f"run folder {run_dir} has checkpoints but no config.json: move it away")
        if run_dir.is_dir():
            shutil.rmtree(run_dir)  # claimed by a run killed before it wrote its config: nothing to keep
        return RunCell(cell, name, "new", init)
    want = cell_settings(spec, cell)
    cfg = load_run_config(cfg_path)
    have = run_settings(cfg)  # the names --resume checks
    for key, value in want.items():
        if have[key] != value:
            raise StudyError(
                f"run {name} exists with {key} {have[key]!r}, the study needs {value!r} "
                f"({cfg_path}): move the run away, or give the study other settings"
            )
    status = "done" if (run_dir / "metrics.json").is_file() else "resume"
    return RunCell(cell, name, status, init, Path(cfg.trained_by) if cfg.trained_by else None)


def cell_settings(spec: StudySpec, cell: Cell) -> dict[str, Any]:
    """The settings a cell's run must have, by option name, and the preset's numbers a study may set."""
    preset = study_preset(spec)
    return {
        "task": cell.task,
        "curriculum": cell.curriculum,
        "scene": cell.scene,
        "seed": cell.seed,
        "preset": spec.preset,
        "budget": spec.budget,
        "inputs": spec.inputs,
        "scenes": list(cell.training),
        "benchmark": spec.tested_on(cell),
    } | {key: getattr(preset, key) for key in PRESET_OPTIONS}


def study_preset(spec: StudySpec) -> ExperimentPreset:
    """The preset of the study's runs: its own, with the study's ``--lattice-spacing`` and ``--curriculum-scale``."""
    return replace(get_preset(spec.preset), **{k: v for k in PRESET_OPTIONS if (v := getattr(spec, k))})


def homes_argv(cell: Cell) -> list[str]:
    """``--scene HOME``, or ``--scenes FAMILY:A-B`` for a cell of several homes (consecutive seeds of a family)."""
    return ["--scene", cell.scene] if cell.homes == 1 else ["--scenes", scenes_option(cell.training)]


def run_argv(spec: StudySpec, rc: RunCell, root: Path, device: str = "cpu") -> list[str]:
    """The ``benchmark run`` command line of a cell (``--resume`` for a started run) training on ``device``."""
    base = [sys.executable, "-m", "benchmark.cli", "run", "--data-root", str(root), "--device", device]
    if rc.status == "resume":
        return [*base, "--resume", rc.name]
    c = rc.cell
    argv = [
        *base,
        "--task",
        c.task,
        "--curriculum",
        c.curriculum,
        "--seed",
        str(c.seed),
        *homes_argv(c),
        "--preset",
        spec.preset,
        "--budget",
        str(spec.budget),
        "--name",
        rc.name,
        "--inputs",
        spec.inputs,
    ]
    argv += ["--benchmark", spec.tested_on(c)] if spec.tested_on(c) else []
    for key in PRESET_OPTIONS:
        argv += [option_flag(key), f"{getattr(spec, key):g}"] if getattr(spec, key) else []
    argv += ["--trained-by", str(rc.trained_by)] if rc.trained_by else []
    return argv + (["--init", rc.init] if rc.init else [])


def twin_plan(spec: StudySpec, rc: RunCell, roots: list[Path], idle: bool = False) -> tuple[RunCell, bool]:
    """A cell as it is to start (``roots[0]``: the study's data root), and whether to wait (``.twins``): while
    its twin is being trained, or while it is left half trained by a stopped study and the study has other cells
    to run (``idle``: none). A new cell whose twin has finished reuses its training (``trained_by``); a started
    one does too (``restart``) once the twin is checked to train what it trains, else it continues its own."""
    if rc.status not in ("new", "resume") or rc.init or rc.trained_by:
        return rc, False
    twin = find_twin(cell_settings(spec, rc.cell), rc.name, roots)
    if twin is None:
        return rc, False
    if not twin.finished:
        return rc, twin.active() or (twin.partial and not idle)
    if rc.status == "resume":
        mine = load_run_config(run_path(roots[0], rc.name) / "config.json")
        try:
            check_same_training(mine, load_run_config(twin.run_dir / "config.json"), twin.run_dir)
        except AstarNavError:
            return rc, False  # other prepared files (e.g. another VAE): its own training is not the twin's
        return replace(rc, status="restart", trained_by=twin.run_dir), False
    return replace(rc, trained_by=twin.run_dir), False


def least_busy_gpu(busy: list[int], gpus: int) -> int:
    """The GPU (of ``gpus``) running the fewest of the ``busy`` runs' GPUs, lowest index first."""
    return min(range(gpus), key=lambda g: (busy.count(g), g))


def cell_config(spec: StudySpec, cell: Cell) -> RunConfig:
    """The config ``benchmark run`` makes for a new cell (before preparation)."""
    preset = study_preset(spec)
    return RunConfig(
        name=spec.run_name(cell),
        task=cell.task,
        curriculum=cell.curriculum,
        scene=cell.scene,
        seed=cell.seed,
        env_id=DEFAULT_ENV_ID,
        budget=spec.budget,
        preset=preset,
        obs=preset.obs,
        scenes=cell.training,
        benchmark=spec.tested_on(cell),
    )


def prepare_shared(
    spec: StudySpec, root: Path, cell: Cell, jobs: int = 1, vae_ready: Callable[[], None] | None = None
) -> None:
    """Scenes, episodes, VAE, latent caches, the benchmark's file and the baselines of ``cell``'s homes, once,
    before runs on them race to build them; the caches of several homes ``jobs`` at a time. ``vae_ready`` is
    called once the VAE is trained, before the caches (hours for many homes): the archive keeps it then."""
    from benchmark.home_cache_pool import build_home_caches
    from benchmark.record import record_baselines
    from benchmark.run_homes import prepare_homes
    from benchmark.run_inputs import prepare_inputs, training_cache

    cfg = cell_config(spec, cell)
    cfg, inputs = prepare_homes(cfg, root) if cfg.multi_home else prepare_inputs(cfg, root)
    if vae_ready is not None:
        vae_ready()
    if cfg.obs == "cached":
        if inputs.homes:
            build_home_caches(cfg, inputs, root, jobs)
        training_cache(cfg, inputs)
    bench = cell_benchmark(spec, cell, root)
    if bench is not None:
        for line in record_baselines(bench, root, cfg.preset.test_episodes, cfg.preset.sensor):
            tqdm.write(f"baseline {line}")


def _log_tail(path: Path, lines: int = 6) -> str:
    try:
        text = path.read_text(errors="replace").replace("\r", "\n")
    except OSError:
        return ""
    return "\n".join([ln for ln in text.splitlines() if ln.strip()][-lines:])


def execute_cells(
    spec: StudySpec,
    cells: list[RunCell],
    root: Path,
    jobs: int,
    on_done: Any = None,
    progress: bool = True,
    device: str = "cpu",
    gpus: int = 0,
    reuse: list[Path] | None = None,
    on_idle: Callable[[], None] | None = None,
    on_tick: Callable[[], None] | None = None,
) -> list[str]:
    """Run ``cells`` (``jobs`` at a time) training on ``device``; ``on_done(cell)`` after each success,
    ``on_idle()`` whenever a run is going and no cell waits for the free slot (``.prepare_ahead``), and
    ``on_tick()`` every ``TICK_S`` while runs go and once they are stopped (the archive's progress). Returns
    failure messages. On ``cuda`` each run sees one of the ``gpus`` GPUs (``CUDA_VISIBLE_DEVICES``), the least
    busy one. A new cell whose twin (in ``root`` or a ``reuse`` data root) has finished reuses its training; one
    whose twin is being trained waits for it, behind the other cells."""
    logs = study_dir(root, spec.name) / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "TQDM_MININTERVAL": "30", "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    queue, running, failures, shown = list(cells), [], [], ""
    roots, waiting, looked, ticked = [root, *(reuse or [])], [], time.time(), time.time()
    gpu_of: dict[int, int] = {}  # child pid -> its GPU
    # no rate or time left: tqdm would extrapolate them from this session's runs, and one resumed near its end
    # or reusing another's training makes a day's grid look like minutes
    bar = tqdm(
        total=len(cells),
        desc=f"study {spec.name}",
        unit="run",
        disable=not progress,
        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} runs [{elapsed}{postfix}]",
    )
    try:
        while queue or running or waiting:
            if waiting and time.time() - looked >= TWIN_POLL_S:  # look again for the twins waited for
                queue, waiting, looked = [*queue, *waiting], [], time.time()
            while queue and len(running) < jobs:
                rc = queue.pop(0)
                cell, wait = twin_plan(spec, rc, roots, idle=not (queue or running or waiting))
                if wait:
                    waiting.append(cell)
                    continue
                reused = f" (the training of {cell.trained_by} reused)" if cell.trained_by else ""
                if cell.status == "restart":  # its partial training repeats the finished twin's, or is trained again
                    shutil.rmtree(run_path(root, cell.name))
                    reused += ", its own partial training dropped" if cell.trained_by else " (trained again)"
                log = open(logs / f"{cell.name}.log", "a", buffering=1)
                log.write(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} {cell.status}: {cell.name}{reused}\n")
                child_env = env
                if device == "cuda":
                    gpu = least_busy_gpu([gpu_of[p.pid] for _, p, *_ in running], gpus)
                    child_env = {**env, "CUDA_VISIBLE_DEVICES": str(gpu)}
                proc = subprocess.Popen(
                    run_argv(spec, cell, root, device),
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    env=child_env,
                    preexec_fn=arm_parent_death_signal,
                )
                if device == "cuda":
                    gpu_of[proc.pid] = gpu
                running.append((cell, proc, log, time.time()))
            if on_idle is not None and running and len(running) < jobs and not (queue or waiting):
                on_idle()
            if on_tick is not None and running and time.time() - ticked >= TICK_S:
                on_tick()
                ticked = time.time()
            label = "running " + ", ".join(c.label for c, *_ in running)
            label += f"; waiting for the twins of {', '.join(c.label for c in waiting)}" if waiting else ""
            if label != shown:  # redraw only when the set of running cells changes (the bar goes to a log)
                bar.set_postfix_str(label)
                shown = label
            time.sleep(POLL_S)
            for item in [r for r in running if r[1].poll() is not None]:
                cell, proc, log, t0 = item
                running.remove(item)
                log.close()
                minutes = (time.time() - t0) / 60
                if proc.returncode == 0:
                    tqdm.write(f"finished {cell.name} in {minutes:.1f} min")
                    if on_done is not None:
                        on_done(cell)
                else:
                    failures.append(
                        f"{cell.name} failed (exit {proc.returncode} after {minutes:.1f} min; "
                        f"log {logs / (cell.name + '.log')}):\n{_log_tail(logs / (cell.name + '.log'))}"
                    )
                    tqdm.write(failures[-1])
                bar.update(1)
    finally:
        for _cell, proc, _log, _t0 in running:  # interrupted: stop the children, their runs resume next time
            proc.terminate()
        for _cell, proc, log, _t0 in running:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
            log.close()
        if on_tick is not None and running:
            on_tick()
        bar.close()
    return failures
