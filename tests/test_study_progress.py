"""An unfinished run kept in a study's archive (``benchmark.study.progress``): its newest checkpoint is kept and
refreshed, dropped once the run is archived finished, and a new data root restores it as a run to resume; a
real smoke study stopped by SIGTERM mid-run is continued on another data root from where it stopped."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from benchmark.cli import main as cli_main
from benchmark.presets import get_preset
from benchmark.study.progress import progress_path, restore_progress, save_progress
from benchmark.study.runner import cell_config, classify
from benchmark.study.spec import StudySpec
from tests.timeouts import guard_s

SPEC = StudySpec("kept", ("pointnav",), (0,), "smoke", get_preset("smoke").budget, scene="quantico-0")
(CELL,) = SPEC.cells()
NAME = SPEC.run_name(CELL)


def started_run(root: Path, iterations: list[int]) -> Path:
    """A started run of the cell with a checkpoint at each of ``iterations`` (their bytes name them)."""
    run_dir = root / "runs" / NAME
    (run_dir / "checkpoints").mkdir(parents=True)
    cell_config(SPEC, CELL).with_changes(vae=str(root / "scenes" / "quantico-0" / "vae" / "smoke.safetensors")).save(
        run_dir / "config.json"
    )
    for it in iterations:
        (run_dir / "checkpoints" / f"model_{it}.pt").write_bytes(f"iteration {it}".encode())
    return run_dir


def test_the_newest_checkpoint_is_kept_refreshed_and_restored_on_a_new_data_root(tmp_path):
    root, archive, other = tmp_path / "here", tmp_path / "archive", tmp_path / "there"
    assert save_progress(archive, SPEC, root, [CELL]) == []  # nothing started: nothing kept
    run_dir = started_run(root, [4, 8])
    assert save_progress(archive, SPEC, root, [CELL]) == [f"kept the progress of {NAME} (model_8.pt)"]
    kept = progress_path(archive, NAME)
    assert sorted(p.name for p in (kept / "checkpoints").iterdir()) == ["model_8.pt"]
    assert str(root) not in (kept / "config.json").read_text()  # the archive names no machine path
    assert save_progress(archive, SPEC, root, [CELL]) == []  # the same checkpoint: not copied again
    (run_dir / "checkpoints" / "model_12.pt").write_bytes(b"iteration 12")
    assert save_progress(archive, SPEC, root, [CELL]) == [f"kept the progress of {NAME} (model_12.pt)"]
    assert sorted(p.name for p in (kept / "checkpoints").iterdir()) == ["model_12.pt"]

    assert restore_progress(archive, SPEC, other, CELL) == f"restored unfinished run {NAME} (resumes after model_12.pt)"
    restored = other / "runs" / NAME
    assert (restored / "checkpoints" / "model_12.pt").read_bytes() == b"iteration 12"
    cfg = json.loads((restored / "config.json").read_text())
    assert cfg["vae"] == str(other.resolve() / "scenes" / "quantico-0" / "vae" / "smoke.safetensors")
    assert classify(SPEC, other, CELL).status == "resume"
    assert restore_progress(archive, SPEC, other, CELL) is None  # the data root has the run: its own stays

    (archive / "runs" / NAME).mkdir(parents=True)
    (archive / "runs" / NAME / "metrics.json").write_text("{}")
    assert save_progress(archive, SPEC, root, [CELL]) == [] and not kept.exists()  # archived finished: dropped


def test_a_finished_run_is_not_kept_as_progress(tmp_path):
    run_dir = started_run(tmp_path / "here", [4])
    (run_dir / "metrics.json").write_text("{}")
    assert save_progress(tmp_path / "archive", SPEC, tmp_path / "here", [CELL]) == []
    assert not (tmp_path / "archive").exists()


def _wait_for(what: str, done, proc: subprocess.Popen, timeout: float) -> None:
    end = time.time() + guard_s(timeout)
    while not done():
        assert proc.poll() is None, f"the study ended before {what}"
        assert time.time() < end, f"timed out waiting for {what}"
        time.sleep(0.5)


@pytest.mark.slow
def test_a_study_stopped_mid_run_is_continued_from_its_archive_on_another_data_root(tmp_path, capsys):
    """SIGTERM stops the study as Ctrl-C does; the archive then holds the run's newest checkpoint, and a new data
    root restores it, resumes it past that iteration and finishes it."""
    root, archive, other = tmp_path / "here", tmp_path / "archive", tmp_path / "there"
    budget = get_preset("smoke").budget * 20  # 160 iterations: long enough to stop in the middle
    name = replace(SPEC, budget=budget).run_name(CELL)
    argv = ["study", "kept", "--curricula", "pointnav", "--seeds", "1", "--preset", "smoke", "--budget", str(budget)]
    argv += ["--archive", str(archive)]
    ckpts = root / "runs" / name / "checkpoints"
    proc = subprocess.Popen(
        [sys.executable, "-m", "benchmark.cli", *argv, "--data-root", str(root)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=Path(__file__).parents[1],
    )
    try:
        _wait_for("a checkpoint past the first", lambda: len(list(ckpts.glob("model_*.pt"))) >= 2, proc, 600)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(guard_s(60)) == 130  # interrupted, its clean-up done
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (root / "runs" / name / "metrics.json").exists()
    (kept,) = (progress_path(archive, name) / "checkpoints").iterdir()
    stopped_at = int(kept.stem.split("_")[1])
    assert list((archive / "scenes" / "quantico-0" / "vae").glob("*.safetensors"))  # the VAE it reads

    assert cli_main([*argv, "--data-root", str(other)]) == 0
    out = capsys.readouterr().out
    assert f"restored unfinished run {name} (resumes after {kept.name})" in out and "1 to resume" in out
    metrics = json.loads((other / "runs" / name / "metrics.json").read_text())
    assert metrics["train"]["iterations"] == 160 and len(metrics["test_episodes"]) > 0
    log = (other / "runs" / name / "train.log").read_text()
    resumed = [int(it) for it in re.findall(r"Learning iteration (\d+)/", log)]
    assert resumed and stopped_at <= min(resumed) <= stopped_at + 1, "trained on from the kept checkpoint"
    assert not progress_path(archive, name).exists() and (archive / "runs" / name / "metrics.json").is_file()
