"""A study archive is committed whole: the repository's ``.gitignore`` ignores run folders (``runs/``) everywhere
but inside ``results/studies/*/``, where ``benchmark study --archive`` keeps each finished run."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def ignored(path: str) -> bool:
    """Whether git would leave ``path`` (relative to the checkout) out of a commit."""
    return subprocess.run(["git", "check-ignore", "-q", path], cwd=REPO).returncode == 0


@pytest.mark.skipif(shutil.which("git") is None or not (REPO / ".git").exists(), reason="not a git checkout")
def test_archived_runs_are_committed_and_other_run_folders_are_not():
    run = "results/studies/some-study/runs/pointnav-swp10-quantico-0-cpu-s0"
    for name in ("metrics.json", "config.json", "history.csv", "manifest.json", "board.json.gz", "checkpoints/m.pt"):
        assert not ignored(f"{run}/{name}"), name
    progress = "results/studies/some-study/progress/pointnav-swp10-quantico-0-cpu-s0"  # an unfinished run's
    assert not ignored(f"{progress}/config.json") and not ignored(f"{progress}/checkpoints/model_40.pt")
    assert ignored("runs/pointnav-swp10-quantico-0-cpu-s0/metrics.json")  # a data root inside the checkout
