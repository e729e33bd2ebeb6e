"""A study cell's twin: a run elsewhere that trains what the cell trains, tested on another benchmark.

Two studies that share cells (the same home, curriculum, seed and settings, tested on different benchmarks)
train each shared policy once. A new cell whose twin has finished becomes ``benchmark run --trained-by TWIN``
(only the evaluation runs, checked by ``benchmark.run_reuse``). A cell whose twin is being trained, its
heartbeat beaten (``benchmark.rundir.heartbeat``: training or evaluating), waits for it while the study runs its
other cells. A twin whose process stopped part way (a session's end) is likely to be resumed by its own study, so
the cell waits behind the others; once nothing else is left to run, it trains. A twin made by a version without
the heartbeat counts as being trained while its checkpoints or log were written in the last ``ACTIVE_S``.

Twins are looked for in the study's own data root and in each ``--reuse`` data root.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.policy import latest_checkpoint
from astarnav_core.errors import AstarNavError
from benchmark.presets import PRESET_OPTIONS
from benchmark.run_config import RunConfig, load_run_config
from benchmark.run_reuse import unchecked  # a twin differs from its cell in these alone
from benchmark.rundir import alive, runs_dir

ACTIVE_S = 1800.0  # a twin without a heartbeat, written to within this many seconds, is being trained


@dataclass(frozen=True)
class Twin:
    """A run folder training the same policy as a cell; ``finished``: it wrote metrics.json."""

    run_dir: Path
    finished: bool

    @property
    def partial(self) -> bool:
        """Whether the unfinished twin has a checkpoint: training that its own study is likely to resume."""
        return not self.finished and latest_checkpoint(self.run_dir / "checkpoints") is not None

    def active(self, now: float | None = None) -> bool:
        """Whether a process is working on the unfinished twin: its heartbeat, or for a run without one, its
        checkpoints or log written in the last ``ACTIVE_S``."""
        if self.finished:
            return False
        now = time.time() if now is None else now
        beating = alive(self.run_dir, now)
        if beating is not None:
            return beating
        files = [self.run_dir / "train.log", *(self.run_dir / "checkpoints").glob("*.pt")]
        newest = max((f.stat().st_mtime for f in files if f.exists()), default=0.0)
        return now - newest < ACTIVE_S


def run_settings(cfg: RunConfig) -> dict[str, Any]:
    """A run's settings by option name and the preset's numbers a study may set: what a study cell's settings are
    matched with."""
    return cfg.settings() | {key: getattr(cfg.preset, key) for key in PRESET_OPTIONS}


def _training(settings: dict[str, Any], ignored: tuple[str, ...]) -> dict[str, Any]:
    return {k: v for k, v in settings.items() if k not in ignored}


def _configs(root: Path) -> list[tuple[Path, RunConfig]]:
    """Every readable run config under ``root`` (a run folder that cannot be read is no one's twin)."""
    out = []
    for cfg_path in sorted(runs_dir(root).glob("*/config.json")):
        try:
            out.append((cfg_path.parent, load_run_config(cfg_path)))
        except AstarNavError:
            continue
    return out


def find_twin(want: dict[str, Any], name: str, roots: list[Path]) -> Twin | None:
    """The run (other than ``name`` in the first root) whose settings equal ``want`` but for its name and
    benchmark, finished ones first; ``want`` holds a cell's settings as ``run_settings`` gives them."""
    ignored = unchecked(want["curriculum"])  # a PointNav cell of a --curriculum-scale study reuses plain PointNav
    training = _training(want, ignored)
    found: list[Twin] = []
    for i, root in enumerate(roots):
        for run_dir, cfg in _configs(root):
            if i == 0 and run_dir.name == name or cfg.init:
                continue  # the cell itself; a fine-tune's twin would need its start checked too
            have = run_settings(cfg)
            if _training({k: have.get(k) for k in want}, ignored) == training:
                found.append(Twin(run_dir, (run_dir / "metrics.json").is_file()))
    return max(found, key=lambda t: t.finished, default=None)
