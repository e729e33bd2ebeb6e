"""Study cells whose training another run already did (``benchmark.study.twins``): a finished run of the same
settings tested on another benchmark makes the cell ``benchmark run --trained-by`` it; one being trained is
waited for behind the other cells; one left unfinished, or of other settings, is not a twin.

The run-level reuse (the checkpoint copied and checked, only the evaluation run) is
``tests/test_run_benchmark.py``'s."""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from dataclasses import replace

from benchmark.presets import get_preset
from benchmark.run_config import load_run_config
from benchmark.run_reuse import same_settings
from benchmark.rundir import HEARTBEAT, HEARTBEAT_S, alive, heartbeat
from benchmark.study import runner
from benchmark.study.archive import save_run
from benchmark.study.runner import RunCell, cell_config, execute_cells, run_argv, twin_plan
from benchmark.study.spec import StudySpec
from benchmark.study.study import typical_run
from benchmark.study.twins import ACTIVE_S, find_twin

SPEC = StudySpec("twins", ("pointnav", "swp10"), (0,), "smoke", get_preset("smoke").budget, scene="quantico-1")
POINTNAV, SWP10 = SPEC.cells()


def new(cell) -> RunCell:
    return RunCell(cell, SPEC.run_name(cell), "new")


def write_run(root, cell, name: str, finished: bool, **changes) -> os.PathLike:
    """A run folder of ``cell``'s training named ``name`` (tested on another benchmark unless ``changes`` say)."""
    run_dir = root / "runs" / name
    (run_dir / "checkpoints").mkdir(parents=True)
    cell_config(SPEC, cell).with_changes(**({"name": name, "benchmark": "pointnav-unseen-v1"} | changes)).save(
        run_dir / "config.json"
    )
    (run_dir / "train.log").write_text("training\n")
    if finished:
        (run_dir / "metrics.json").write_text("{}")
    return run_dir


def record_starts(monkeypatch, path) -> None:
    """Each run the study starts appends ``NAME TRAINED_BY`` to ``path`` instead of running."""
    record = "import sys; open(sys.argv[1], 'a').write(sys.argv[2] + ' ' + sys.argv[3] + '\\n')"
    monkeypatch.setattr(
        runner,
        "run_argv",
        lambda spec, rc, root, device: [sys.executable, "-c", record, str(path), rc.name, str(rc.trained_by)],
    )


def test_a_finished_run_of_the_same_training_tested_elsewhere_is_reused(tmp_path):
    root, other = tmp_path / "study", tmp_path / "other"
    twin = write_run(other, POINTNAV, "pointnav-elsewhere", finished=True)
    rc, wait = twin_plan(SPEC, new(POINTNAV), [root, other])
    assert rc.trained_by == twin and not wait
    argv = run_argv(SPEC, rc, root)
    assert argv[argv.index("--trained-by") + 1] == str(twin) and "--resume" not in argv
    assert twin_plan(SPEC, new(SWP10), [root, other]) == (new(SWP10), False)  # another curriculum: no twin


def test_runs_of_other_settings_are_no_twins(tmp_path):
    root = tmp_path / "study"
    write_run(root, POINTNAV, "other-seed", finished=True, seed=7)
    write_run(root, POINTNAV, "other-budget", finished=True, budget=SPEC.budget + 1)
    preset = cell_config(SPEC, POINTNAV).preset
    write_run(root, POINTNAV, "other-lattice", finished=True, preset=replace(preset, lattice_spacing=2.0))
    assert twin_plan(SPEC, new(POINTNAV), [root]) == (new(POINTNAV), False)
    swp_preset = cell_config(SPEC, SWP10).preset
    write_run(root, SWP10, "other-schedule", finished=True, preset=replace(swp_preset, curriculum_scale=0.5))
    assert twin_plan(SPEC, new(SWP10), [root]) == (new(SWP10), False)


def test_a_pointnav_run_of_another_curriculum_scale_is_a_twin_and_passes_the_reuse_check(tmp_path):
    """PointNav's goals do not depend on the schedule's scale, so a --curriculum-scale study's PointNav cell
    reuses a plain PointNav run; SWP-10's do, so its scaled cell has no such twin."""
    root = tmp_path / "study"
    preset = cell_config(SPEC, POINTNAV).preset
    twin = write_run(root, POINTNAV, "other-scale", finished=True, preset=replace(preset, curriculum_scale=0.5))
    rc, wait = twin_plan(SPEC, new(POINTNAV), [root])
    assert rc.trained_by == twin and not wait
    mine = cell_config(SPEC, POINTNAV)
    assert same_settings(mine, load_run_config(twin / "config.json")) == []
    swp = cell_config(SPEC, SWP10)
    assert same_settings(swp, swp.with_changes(preset=replace(swp.preset, curriculum_scale=0.5))) == ["preset"]


def test_a_run_of_a_curriculum_this_process_does_not_know_is_no_twin_and_breaks_nothing(tmp_path):
    """A data root may hold a run of a plugin's curriculum that is not installed here: it is passed over."""
    root = tmp_path / "study"
    run_dir = write_run(root, POINTNAV, "plugin-run", finished=True)
    cfg = json.loads((run_dir / "config.json").read_text())
    (run_dir / "config.json").write_text(json.dumps(cfg | {"curriculum": "not-installed-here"}))
    assert twin_plan(SPEC, new(POINTNAV), [root]) == (new(POINTNAV), False)


def test_a_twin_being_trained_is_waited_for_and_a_stale_one_is_not(tmp_path):
    root = tmp_path / "study"
    twin = write_run(root, POINTNAV, "pointnav-elsewhere", finished=False)
    assert twin_plan(SPEC, new(POINTNAV), [root]) == (new(POINTNAV), True)
    old = time.time() - ACTIVE_S - 60
    os.utime(twin / "train.log", (old, old))
    assert twin_plan(SPEC, new(POINTNAV), [root]) == (new(POINTNAV), False)  # its study stopped: train it here
    started = RunCell(POINTNAV, SPEC.run_name(POINTNAV), "resume")
    assert twin_plan(SPEC, started, [root]) == (started, False)  # a started cell continues its own training


def test_a_twin_with_a_heartbeat_is_waited_for_while_it_beats_however_old_its_log(tmp_path):
    """An evaluation on another benchmark writes no checkpoint or log for longer than ``ACTIVE_S``; its
    heartbeat keeps it a twin being trained, and a heartbeat stopped (mtime 0) or left by a killed process
    (older than 3 beats) does not."""
    root = tmp_path / "study"
    twin = write_run(root, POINTNAV, "pointnav-elsewhere", finished=False)
    old = time.time() - ACTIVE_S - 60
    os.utime(twin / "train.log", (old, old))
    with heartbeat(twin, every_s=0.05):
        time.sleep(0.1)
        assert (twin / HEARTBEAT).stat().st_mtime > old + ACTIVE_S
        assert twin_plan(SPEC, new(POINTNAV), [root]) == (new(POINTNAV), True)
    assert (twin / HEARTBEAT).stat().st_mtime == 0  # stopped: stale at once
    os.utime(twin / "train.log")  # even with a fresh log, the stopped heartbeat rules
    assert twin_plan(SPEC, new(POINTNAV), [root]) == (new(POINTNAV), False)
    killed = time.time() - 3 * HEARTBEAT_S - 1
    os.utime(twin / HEARTBEAT, (killed, killed))
    assert twin_plan(SPEC, new(POINTNAV), [root]) == (new(POINTNAV), False)
    os.utime(twin / HEARTBEAT)
    assert twin_plan(SPEC, new(POINTNAV), [root]) == (new(POINTNAV), True)


def test_a_heartbeat_waits_for_its_folder_and_survives_its_removal(tmp_path):
    run_dir = tmp_path / "runs" / "late"
    with heartbeat(run_dir, every_s=0.05):
        time.sleep(0.08)
        assert not run_dir.exists()  # it never makes the folder
        run_dir.mkdir(parents=True)
        time.sleep(0.15)
        assert alive(run_dir)
        (run_dir / HEARTBEAT).unlink()
        run_dir.rmdir()  # a failed preparation removes the folder under it
        time.sleep(0.1)
    assert not run_dir.exists() and alive(run_dir) is None


def test_a_twin_left_half_trained_is_waited_for_until_nothing_else_is_left(tmp_path, monkeypatch):
    """Both studies restarted after a session's stop: a cell whose twin was half trained when its study stopped
    goes behind the cell's other work (the twin's study is likely to resume it), and trains once nothing else is
    left, so a study whose twin never comes back still finishes."""
    root, other = tmp_path / "study", tmp_path / "other"
    twin = write_run(other, POINTNAV, "pointnav-elsewhere", finished=False)
    (twin / "checkpoints" / "model_20.pt").write_bytes(b"partial")
    old = time.time() - ACTIVE_S - 60
    for f in (twin / "train.log", twin / "checkpoints" / "model_20.pt"):
        os.utime(f, (old, old))
    assert twin_plan(SPEC, new(POINTNAV), [root, other]) == (new(POINTNAV), True)
    assert twin_plan(SPEC, new(POINTNAV), [root, other], idle=True) == (new(POINTNAV), False)
    started = tmp_path / "started.txt"
    record_starts(monkeypatch, started)
    monkeypatch.setattr(runner, "TWIN_POLL_S", 0.2)
    monkeypatch.setattr(runner, "POLL_S", 0.05)
    assert execute_cells(SPEC, [new(POINTNAV), new(SWP10)], root, jobs=1, progress=False, reuse=[other]) == []
    lines = started.read_text().splitlines()
    assert lines == [f"{SPEC.run_name(SWP10)} None", f"{SPEC.run_name(POINTNAV)} None"]  # trained, last


def test_a_started_cell_whose_twin_finished_drops_its_partial_training_for_the_twins(tmp_path, monkeypatch):
    """A session stopped with a shared cell half trained in both studies: the one reaching it later does not
    train the rest again; a started cell whose twin read other prepared files keeps its own training."""
    root, other = tmp_path / "study", tmp_path / "other"
    name = SPEC.run_name(POINTNAV)
    partial = write_run(root, POINTNAV, name, finished=False, benchmark="")
    (partial / "checkpoints" / "model_20.pt").write_bytes(b"partial")
    twin = write_run(other, POINTNAV, "pointnav-elsewhere", finished=False)
    started = RunCell(POINTNAV, name, "resume")
    os.utime(twin / "train.log")
    assert twin_plan(SPEC, started, [root, other]) == (started, True)  # being trained: wait, never both
    (twin / "metrics.json").write_text("{}")
    rc, wait = twin_plan(SPEC, started, [root, other])
    assert (rc.status, rc.trained_by, wait) == ("restart", twin, False)
    argv = run_argv(SPEC, rc, root)
    assert argv[argv.index("--trained-by") + 1] == str(twin) and "--resume" not in argv
    recorded = tmp_path / "argv.txt"
    record = "import sys, pathlib; pathlib.Path(sys.argv[1]).write_text(str(pathlib.Path(sys.argv[2]).exists()))"
    monkeypatch.setattr(
        runner, "run_argv", lambda spec, rc, root, device: [sys.executable, "-c", record, str(recorded), str(partial)]
    )
    assert execute_cells(SPEC, [rc], root, jobs=1, progress=False) == []
    assert recorded.read_text() == "False"  # the partial run was gone when the reusing run started
    assert "its own partial training dropped" in (root / "studies" / SPEC.name / "logs" / f"{name}.log").read_text()

    vae = tmp_path / "other-vae.pt"
    vae.write_bytes(b"another VAE")
    elsewhere = write_run(tmp_path / "third", POINTNAV, "pointnav-third", finished=True, vae=str(vae))
    write_run(root, POINTNAV, name, finished=False, benchmark="")
    roots = [root, elsewhere.parent.parent]
    assert find_twin(runner.cell_settings(SPEC, POINTNAV), name, roots).run_dir == elsewhere
    assert twin_plan(SPEC, started, roots) == (started, False)


def test_a_waiting_cell_runs_after_the_others_once_its_twin_finishes(tmp_path, monkeypatch):
    root, other = tmp_path / "study", tmp_path / "other"
    twin = write_run(other, POINTNAV, "pointnav-elsewhere", finished=False)
    started = tmp_path / "started.txt"
    record_starts(monkeypatch, started)
    monkeypatch.setattr(runner, "TWIN_POLL_S", 0.3)
    monkeypatch.setattr(runner, "POLL_S", 0.05)
    finish = threading.Timer(1.5, lambda: (twin / "metrics.json").write_text("{}"))
    finish.start()
    try:
        failures = execute_cells(SPEC, [new(POINTNAV), new(SWP10)], root, jobs=1, progress=False, reuse=[other])
    finally:
        finish.cancel()
    assert failures == []
    lines = started.read_text().splitlines()
    assert lines == [f"{SPEC.run_name(SWP10)} None", f"{SPEC.run_name(POINTNAV)} {twin}"]


def test_the_archive_names_a_reused_run_of_another_data_root_without_its_path(tmp_path):
    root, other = tmp_path / "study", tmp_path / "other"
    twin = write_run(other, POINTNAV, "pointnav-elsewhere", finished=True)
    name = SPEC.run_name(POINTNAV)
    run_dir = write_run(root, POINTNAV, name, finished=True, benchmark="", trained_by=str(twin))
    (run_dir / "manifest.json").write_text(json.dumps({"checkpoint": "checkpoints/model_1.pt"}))
    kept = save_run(tmp_path / "archive", SPEC, root, POINTNAV)
    assert json.loads((kept / "config.json").read_text())["trained_by"] == "pointnav-elsewhere"
    assert str(tmp_path) not in (kept / "config.json").read_text()


def test_the_study_names_a_typical_run_from_the_finished_runs_that_trained(tmp_path):
    """The study's first line says what a finished run took (the median over those that trained), instead of
    a rate extrapolated from this session's runs; a run reusing another's training only evaluated."""
    root = tmp_path / "study"
    cells = []
    for k, (seconds, trained_by) in enumerate(((600.0, None), (1800.0, None), (2400.0, None), (60.0, "twin"))):
        run_dir = root / "runs" / f"run-{k}"
        run_dir.mkdir(parents=True)
        train = {"steps": 1} | ({"trained_by": trained_by} if trained_by else {})
        (run_dir / "metrics.json").write_text(json.dumps({"train": train, "seconds": {"total": seconds}}))
        cells.append(RunCell(POINTNAV, f"run-{k}", "done"))
    cells.append(RunCell(SWP10, "run-new", "new"))
    assert typical_run(root, cells) == "; a finished run took 30 min (median of 3)"
    assert typical_run(root, cells[3:]) == ""  # only a reused run and one not started
