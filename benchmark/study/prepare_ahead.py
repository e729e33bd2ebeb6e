"""Prepare the next home set's inputs on a core the study's last runs leave idle.

A study runs its cells one home set at a time, each set's VAE and latent caches made first. With ``--jobs 2`` the
set's last run often runs alone; meanwhile a child process (``python -m benchmark.study.prepare_ahead``) makes the
next set's inputs (a transfer home's VAE and cache, a larger set's VAE and caches), so that the next set starts
with them made. The study waits for that child before it prepares the next set itself, which then finds the files
made and only checks them; a child that failed costs nothing but its time (the study builds what is missing).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from tqdm import tqdm

from astarnav_core.lifeline import arm_parent_death_signal

from .spec import Cell, StudySpec, load_spec, study_dir


class PrepareAhead:
    """One child process preparing ``cell``'s homes (``start`` once a core is idle, ``wait`` before the set)."""

    def __init__(self, spec: StudySpec, root: Path, cell: Cell) -> None:
        self.spec, self.root, self.cell = spec, Path(root), cell
        self.log = study_dir(root, spec.name) / "logs" / f"prepare-{'-'.join(cell.training)}.log"
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        """Start the child (at most once); its output goes to ``logs/prepare-HOMES.log``."""
        if self.proc is not None:
            return
        self.log.parent.mkdir(parents=True, exist_ok=True)
        argv = [sys.executable, "-m", "benchmark.study.prepare_ahead", "--data-root", str(self.root)]
        argv += ["--study", self.spec.name, "--cell", self.cell.label]
        with open(self.log, "a", buffering=1) as log:
            log.write(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} preparing {', '.join(self.cell.training)}\n")
            self.proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, preexec_fn=arm_parent_death_signal)
        tqdm.write(f"preparing {', '.join(self.cell.training)} ahead on an idle core (log {self.log})")

    def wait(self) -> None:
        """Wait for the child, if it started; a failure is named, and the study prepares the set itself."""
        if self.proc is None:
            return
        code = self.proc.wait()
        if code != 0:
            tqdm.write(f"preparing {', '.join(self.cell.training)} ahead failed (exit {code}; log {self.log})")
        self.proc = None

    def stop(self) -> None:
        """Stop the child (the study was interrupted): what it had built whole stays, the rest is built again."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.proc = None


def main(argv: list[str] | None = None) -> int:
    """The child: prepare the inputs of the saved study's cell ``--cell`` (a label, e.g. ``swp10 x4``)."""
    from .runner import prepare_shared

    parser = argparse.ArgumentParser(prog="python -m benchmark.study.prepare_ahead")
    parser.add_argument("--data-root", type=Path, required=True)
    parser.add_argument("--study", required=True)
    parser.add_argument("--cell", required=True)
    args = parser.parse_args(argv)
    spec = load_spec(study_dir(args.data_root, args.study) / "study.json")
    cell = next((c for c in spec.all_cells() if c.label == args.cell), None) if spec else None
    if cell is None:
        parser.error(f"study {args.study!r} has no cell {args.cell!r}")
    prepare_shared(spec, args.data_root, cell, 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
