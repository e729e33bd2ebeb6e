"""Unfinished runs in a study's archive, so that a new machine continues them instead of starting them again.

A study's runs take an hour each on a CPU, and a machine may be replaced (its data root lost) in the middle of
one. While the study runs, every five minutes (``runner.TICK_S``) and when it is stopped, the archive keeps
each started run's ``config.json`` and newest checkpoint (the policy, PPO's optimiser, the curriculum and the
random states) in ``DIR/progress/<run>/``; a new data root restores it as a run to resume. The run's VAE is in
the archive already (``save_inputs``); its latent cache is rebuilt. Once the run finishes, its folder in
``DIR/runs/`` replaces its progress.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable
from pathlib import Path

from agents.policy.runner import latest_checkpoint
from astarnav_core.atomic import atomic_dir, write_json
from benchmark.rundir import run_path

from .portable import localised, portable_run_json
from .spec import Cell, StudySpec

PROGRESS_DIR = "progress"


def progress_path(archive: Path, name: str) -> Path:
    """Where the archive keeps run ``name``'s progress."""
    return Path(archive) / PROGRESS_DIR / name


def _write_run(dest: Path, config: dict, checkpoint: Path, overwrite: bool = False) -> None:
    """A run folder of ``config`` and ``checkpoint`` alone (in ``checkpoints/``), written atomically."""
    with atomic_dir(dest, "run", overwrite=overwrite) as tmp:
        write_json(tmp / "config.json", config)
        (tmp / "checkpoints").mkdir()
        shutil.copy2(checkpoint, tmp / "checkpoints" / checkpoint.name)


def save_progress(archive: Path, spec: StudySpec, root: Path, cells: Iterable[Cell]) -> list[str]:
    """Keep each started, unfinished run's config and newest checkpoint (when newer than the one kept); drop the
    progress of a run the archive holds finished. Returns one line per run saved."""
    lines = []
    for cell in cells:
        name = spec.run_name(cell)
        run_dir, dest = run_path(root, name), progress_path(archive, name)
        if (Path(archive) / "runs" / name / "metrics.json").is_file():
            shutil.rmtree(dest, ignore_errors=True)
            continue
        last = latest_checkpoint(run_dir / "checkpoints") if (run_dir / "config.json").is_file() else None
        if last is None or (run_dir / "metrics.json").is_file() or (dest / "checkpoints" / last.name).is_file():
            continue  # not started, finished (archived by ``save_run``), or kept already
        _write_run(dest, portable_run_json(run_dir / "config.json", root), last, overwrite=True)
        lines.append(f"kept the progress of {name} ({last.name})")
    return lines


def restore_progress(archive: Path, spec: StudySpec, root: Path, cell: Cell) -> str | None:
    """The archived progress of an unfinished run into ``runs/``, to be resumed; None when there is none, or
    the data root has the run already (its own progress is newer or the same)."""
    name = spec.run_name(cell)
    src, dest = progress_path(archive, name), run_path(root, name)
    last = latest_checkpoint(src / "checkpoints") if (src / "config.json").is_file() else None
    if last is None or dest.exists():
        return None
    _write_run(dest, localised(json.loads((src / "config.json").read_text()), root), last)
    return f"restored unfinished run {name} (resumes after {last.name})"
