"""A run folder's lifecycle: claimed only when free, discarded when the job fails before training starts,
a training log that is written line by line (readable after a crash or ``kill -9``), and a heartbeat that says
a process is working on the run (training or evaluating) to a study that would reuse its training."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

from astarnav_core.errors import AstarNavError
from astarnav_core.paths import check_name

HEARTBEAT = "heartbeat"  # touched every HEARTBEAT_S while a process works on the run; mtime 0 once it stops
HEARTBEAT_S = 60.0


def check_free(run_dir: Path, name: str) -> None:
    """Refuse a run name whose folder exists, or whose path is taken by anything else (e.g. a dangling symlink)."""
    if run_dir.is_symlink() and not run_dir.exists():
        raise AstarNavError(
            f"run folder {run_dir} is a dangling symlink (to {run_dir.readlink()}): remove it or pass --name NEW"
        )
    if run_dir.exists():
        raise AstarNavError(f"run folder {run_dir} exists: pass --resume {name} to continue it, or --name NEW")


def started(run_dir: Path) -> bool:
    """Whether training ever began in ``run_dir`` (rsl-rl opens its TensorBoard folder when ``learn`` starts)."""
    return (run_dir / "tensorboard").exists() or (run_dir / "checkpoints").exists()


@contextlib.contextmanager
def discard_unstarted(run_dir: Path) -> Iterator[None]:
    """Remove ``run_dir`` when the job fails before training starts and this job created the folder.

    A failed ``--init`` (or preparation) then leaves no ``runs/NAME`` behind to block the name or to make
    ``--resume`` repeat the error; a run that trained keeps its folder, checkpoints and log.
    """
    created = not (run_dir.exists() or run_dir.is_symlink())
    try:
        yield
    except BaseException:
        if created and run_dir.is_dir() and not run_dir.is_symlink() and not started(run_dir):
            shutil.rmtree(run_dir, ignore_errors=True)
        raise


def open_train_log(run_dir: Path) -> TextIO:
    """``run_dir/train.log`` for appending, line-buffered: each line reaches the file when it is printed."""
    return open(run_dir / "train.log", "a", buffering=1, encoding="utf-8")


def runs_dir(root: Path) -> Path:
    """The folder holding one folder per run."""
    return Path(root) / "runs"


def run_path(root: Path, name: str) -> Path:
    """``<root>/runs/<name>``: the one place a run folder's path is built, after the one name check."""
    return runs_dir(root) / check_name(name, "run name")


def alive(run_dir: Path, now: float | None = None) -> bool | None:
    """Whether a process is working on ``run_dir`` by its heartbeat (beaten within ``3 * HEARTBEAT_S``);
    None when the run has no heartbeat file (made by a version that did not write one)."""
    try:
        beat = (run_dir / HEARTBEAT).stat().st_mtime
    except FileNotFoundError:
        return None
    return (time.time() if now is None else now) - beat < 3 * HEARTBEAT_S


@contextlib.contextmanager
def heartbeat(run_dir: Path, every_s: float = HEARTBEAT_S) -> Iterator[None]:
    """Touch ``run_dir/heartbeat`` every ``every_s`` (once the folder exists) until the block ends, then set its
    mtime to 0, so a run that stopped reads as stopped at once; one killed reads so within ``3 * HEARTBEAT_S``."""
    path = run_dir / HEARTBEAT
    stop = threading.Event()

    def beat() -> None:
        with contextlib.suppress(OSError):  # the folder is made by preparation, or removed when it fails
            path.touch()

    def loop() -> None:
        while True:
            there = run_dir.is_dir()
            if there:
                beat()
            if stop.wait(every_s if there else min(every_s, 1.0)):  # the first beat soon after the folder is made
                return

    thread = threading.Thread(target=loop, name="run-heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        with contextlib.suppress(OSError):
            os.utime(path, (0, 0))


def run_seconds(run_dir: Path, metrics: dict) -> float:
    """A finished run's wall time over every session: ``metrics.json``'s ``seconds.total`` counts the last
    session alone, so the earlier sessions' preparing and training is added (the manifest's ``wall_time_s``
    counts every session's from its start to its last checkpoint, the last session's ``prepare`` and ``train``
    among them). A run reusing another's training (``trained_by``) adds none of it."""
    seconds = metrics.get("seconds", {})
    total = float(seconds.get("total", float("nan")))
    if (metrics.get("train") or {}).get("trained_by"):  # ``run_reuse.reuse_note``
        return total
    try:
        wall = float(json.loads((run_dir / "manifest.json").read_text())["wall_time_s"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return total
    this_session = float(seconds.get("prepare", 0.0)) + float(seconds.get("train", 0.0))
    return total + max(0.0, wall - this_session)
