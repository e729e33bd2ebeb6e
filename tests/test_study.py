"""``benchmark study``: settings, statistics, and a tiny real study (smoke preset) killed and resumed once."""

from __future__ import annotations

import csv
import gzip
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from astarnav_core.atomic import write_json
from benchmark.cli import main as cli_main
from benchmark.study import StudyError, parse_curricula, parse_seeds, resolve_spec
from benchmark.study.archive import portable
from benchmark.study.spec import save_spec
from benchmark.study.stats import episodes_to_success, paired_difference, t_interval
from curricula import make_curriculum, waypoints_at_test
from scene_import.navmap import NavMap
from tests.test_report import assert_reports_a_real_study
from tests.timeouts import guard_s


def test_curricula_and_seeds_are_checked_with_the_valid_values_named():
    assert parse_curricula("PointNav, swp10") == ("pointnav", "swp10")
    with pytest.raises(StudyError, match="unknown curriculum 'swp99'.*curricula: pointnav"):
        parse_curricula("pointnav,swp99")
    with pytest.raises(StudyError, match="twice"):
        parse_curricula("fwp,fwp")
    assert parse_seeds("3") == (0, 1, 2) and parse_seeds("0,4") == (0, 4) and parse_seeds("5,") == (5,)
    for bad in ("a,b", "1.5", "0", "-1,2", "1,1", ""):
        with pytest.raises(StudyError, match="--seeds"):
            parse_seeds(bad)


def test_cli_refuses_bad_jobs_and_bad_lists_before_anything_is_written(tmp_path, capsys):
    root = ["--data-root", str(tmp_path)]
    with pytest.raises(SystemExit) as exc:
        cli_main(["study", "s", "--jobs", "0", *root])
    assert exc.value.code == 2 and "--jobs" in capsys.readouterr().err
    assert cli_main(["study", "s", "--curricula", "pointnav,nope", *root]) == 2
    assert "unknown curriculum 'nope'" in capsys.readouterr().err
    assert cli_main(["study", "s", "--seeds", "x", *root]) == 2
    assert "seeds are integers" in capsys.readouterr().err
    assert not (tmp_path / "studies").exists()


def test_an_archive_that_is_not_one_is_refused_and_left_as_it_was(tmp_path, capsys):
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "mine.txt").write_text("mine")
    (tmp_path / "file").write_text("a file")
    for bad, said in ((notes, "did not make"), (tmp_path / "file", "is not a folder")):
        argv = ["study", "tiny", "--archive", str(bad), "--data-root", str(tmp_path / "data")]
        assert cli_main(argv) == 2
        assert said in capsys.readouterr().err
    assert (notes / "mine.txt").read_text() == "mine" and sorted(p.name for p in notes.iterdir()) == ["mine.txt"]
    assert not (tmp_path / "data").exists()
    argv = ["study", "tiny", "--archive", str(tmp_path / "new"), "--seeds", "0,0", "--data-root", str(tmp_path / "d")]
    assert cli_main(argv) == 2 and "seeds must be distinct" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()  # refused settings: no archive folder made


def test_a_study_folder_of_other_settings_is_refused_naming_the_setting(tmp_path):
    spec = resolve_spec("s1", tmp_path, "pointnav,fwp", "2", "smoke")
    save_spec(spec, tmp_path)
    assert resolve_spec("s1", tmp_path) == spec  # no flags: continue with the saved settings
    assert resolve_spec("s1", tmp_path, seeds="0,1") == spec  # the same seeds, spelled as a list
    with pytest.raises(StudyError, match="--seeds 0,1, not 0,1,2"):
        resolve_spec("s1", tmp_path, seeds="3")
    with pytest.raises(StudyError, match="--curricula pointnav,fwp, not pointnav"):
        resolve_spec("s1", tmp_path, curricula="pointnav")
    with pytest.raises(StudyError, match="--budget"):
        resolve_spec("s1", tmp_path, budget=999)
    with pytest.raises(StudyError, match="--preset"):
        resolve_spec("s1", tmp_path, preset="cpu")
    fwp1 = next(c for c in spec.cells() if c.label == "fwp" and c.seed == 1)
    assert spec.run_name(fwp1) == "pointnav-fwp-quantico-0-smoke-s1"  # benchmark run's own default name
    other = resolve_spec("s2", tmp_path, preset="smoke", budget=999)
    assert other.run_name(other.cells()[0]) == "pointnav-pointnav-quantico-0-smoke-s0-b999"
    with pytest.raises(StudyError, match="--transfer fine-tunes the best swp10 run"):
        resolve_spec("s1", tmp_path, transfer=True)
    tl = resolve_spec("s3", tmp_path, "pointnav,swp10", "2", "smoke", transfer=True)
    from benchmark.study.report import table_rows, transfer_against_pointnav

    rows = table_rows(tl, [], transfer=True)  # no run finished yet: the rows still read, with the paper's TL
    assert [(r[0], r[-2]) for r in rows] == [("tl-swp10", "0.87"), ("scratch-swp10", "-"), ("scratch-pointnav", "-")]
    from benchmark.study.report import RunResult

    def finished(cell, spl):  # a finished transfer run with these per-episode SPLs
        eps = [{"spl": v, "success": 1.0, "softspl": v} for v in spl]
        test = {k: float(np.mean([e[k] for e in eps])) for k in ("spl", "success", "softspl")}
        return RunResult(cell, cell.label, tmp_path, {"test": test, "test_episodes": eps})

    tl_cell, scratch_cell, plain_cell = tl.transfer_cells()
    runs = [finished(tl_cell, [0.9] * 40), finished(scratch_cell, [0.5, 0.7] * 20)]
    rows = table_rows(tl, runs, transfer=True)
    assert rows[1][7] == "reference" and rows[0][7].startswith("+0.300 [") and rows[0][8] == "beats scratch"
    assert rows[2][7] == "-"  # plain PointNav from scratch has not finished: nothing to pair
    assert transfer_against_pointnav(tl, runs) == []
    runs.append(finished(plain_cell, [1.0] * 40))
    assert table_rows(tl, runs, transfer=True)[2][7].startswith("+0.400 [")  # scratch-pointnav vs scratch-swp10
    (line,) = transfer_against_pointnav(tl, runs)
    assert line.startswith("tl-swp10 against scratch-pointnav (paired): -0.100 [") and "below scratch-pointnav" in line
    assert [(c.label, c.task, c.curriculum, c.scene, c.init_from) for c in tl.transfer_cells()] == [
        ("tl-swp10", "pointnav_tl", "swp10", "pleasant-0", "swp10"),
        ("scratch-swp10", "pointnav", "swp10", "pleasant-0", None),
        ("scratch-pointnav", "pointnav", "pointnav", "pleasant-0", None),
    ]
    assert tl.run_name(plain_cell) == "pointnav-pointnav-pleasant-0-smoke-s0"  # benchmark run's own default name


def test_a_study_on_the_gibson_scale_home_transfers_to_its_benchmarks_other_home(tmp_path):
    v2 = resolve_spec("v2", tmp_path, "pointnav,swp10", "1", "smoke", transfer=True, scene="gibson-quantico-0")
    assert v2.scene == "gibson-quantico-0"
    assert v2.run_name(v2.cells()[0]) == "pointnav-pointnav-gibson-quantico-0-smoke-s0"
    assert [(c.task, c.scene) for c in v2.transfer_cells()] == [
        ("pointnav_tl", "gibson-pleasant-0"),
        ("pointnav", "gibson-pleasant-0"),
        ("pointnav", "gibson-pleasant-0"),
    ]
    save_spec(v2, tmp_path)
    with pytest.raises(StudyError, match="--scene gibson-quantico-0, not quantico-0"):
        resolve_spec("v2", tmp_path, scene="quantico-0")
    with pytest.raises(StudyError, match="has no built-in benchmark to test on; study scenes: gibson-quantico-0"):
        resolve_spec("v3", tmp_path, scene="my-lab")
    with pytest.raises(StudyError, match="names no transfer home"):
        resolve_spec("v4", tmp_path, "swp10", "1", "smoke", transfer=True, scene="pleasant-0")


def test_t_interval_and_paired_difference_on_known_values():
    ci = t_interval([0.5, 0.7, 0.9])
    assert ci.mean == pytest.approx(0.7) and ci.half == pytest.approx(4.302653 * 0.2 / math.sqrt(3), rel=1e-5)
    assert math.isnan(t_interval([0.4]).half) and t_interval([]).n == 0
    rng = np.random.default_rng(0)
    ref = rng.uniform(0, 1, 300)
    better = paired_difference(ref + 0.1 + rng.normal(0, 0.05, 300), ref)
    assert better.low > 0.08 and better.high < 0.12 and better.p_value < 1e-6 and better.verdict() == "beats PointNav"
    same = paired_difference(ref, ref)
    assert same.mean == 0 and same.p_value == 1.0 and same.verdict().startswith("not distinguishable")
    # most episodes a hair better, a few failed outright: the mean's CI is below 0, the ranks lean up
    mixed = ref + 0.01
    mixed[:30] = 0.0
    split = paired_difference(mixed, ref)
    assert split.high < 0 and split.p_value < 1e-6 and split.rank_sign > 0
    assert split.verdict().startswith("not distinguishable")
    # a few failed and the rest tie within noise: the CI is below 0, the ranks are not significant
    noisy = ref + rng.normal(0, 0.05, 300)
    noisy[:12] = 0.0
    weak = paired_difference(noisy, ref)
    assert weak.high < 0 and weak.p_value > 0.05 and weak.verdict().startswith("not distinguishable")
    worse = paired_difference(ref - 0.1 + rng.normal(0, 0.05, 300), ref)
    assert worse.rank_sign < 0 and worse.verdict() == "below PointNav"
    with pytest.raises(ValueError):
        paired_difference([1.0, 2.0], [1.0])


def test_sample_efficiency_counts_final_goal_episodes_only():
    episode = np.arange(1, 1001)
    stage = np.where(episode <= 400, 0, 1)  # waypoints first, the final goal alone from episode 401
    success = np.where(episode <= 400, 1.0, (episode > 700).astype(float))  # fails until 700, then succeeds
    # the running rate over the last 200 final-goal episodes reaches 0.8 once 160 of them succeeded: episode 860
    assert episodes_to_success(episode, success, stage, final_stage=1) == 860
    assert episodes_to_success(episode, success, stage, final_stage=None) is None  # WP-N: never the goal alone
    assert episodes_to_success(episode, np.zeros(1000), stage, final_stage=1) is None


def test_curricula_name_their_final_stage_and_waypoints_at_test():
    free = np.ones((40, 40), dtype=bool)
    navmap = NavMap(free=free, origin=(0.0, 0.0), resolution=0.1, floor_z=0.0, obstacles=~free)
    assert make_curriculum("pointnav", navmap).final_stage() == 0
    assert make_curriculum("wp4", navmap).final_stage() is None
    assert make_curriculum("swp10", navmap).final_stage() == 6
    assert make_curriculum("fwp", navmap).final_stage() == 1
    assert make_curriculum("adaptive", navmap).final_stage() == 6
    assert [waypoints_at_test(c) for c in ("pointnav", "wp4", "swp10", "fwp", "wp10")] == [0, 4, 0, 0, 10]


def test_a_run_whose_budget_ended_before_the_goal_alone_is_warned_and_named_in_the_report(tmp_path):
    from benchmark.schedule import plan_schedule, unfinished_warning
    from benchmark.study.report import RunResult, unfinished_note

    free = np.ones((40, 40), dtype=bool)
    navmap = NavMap(free=free, origin=(0.0, 0.0), resolution=0.1, floor_z=0.0, obstacles=~free)
    swp10, wp4 = make_curriculum("swp10", navmap), make_curriculum("wp4", navmap)
    short = {"curriculum": "swp10", "stage": 5, "episodes": 16674}
    warned = unfinished_warning(swp10, short)
    assert "stage 5 of 6 of swp10 after 16,674 training episodes" in warned
    assert "--curriculum-scale 0.13 (now 1) to give the goal alone from 60% of ~16,674 episodes" in warned
    planned = plan_schedule(make_curriculum("swp10", navmap, scale=0.25), 2_500_000, 150)
    assert "--curriculum-scale 0.12 (now 0.25)" in planned.warning()  # 16,666 episodes in a home like Pleasant
    assert plan_schedule(make_curriculum("swp10", navmap, scale=0.12), 2_500_000, 150).warning() is None
    assert unfinished_warning(swp10, short | {"stage": 6}) is None  # it reached the goal alone
    assert unfinished_warning(wp4, short) is None  # WP-N never gives the goal alone: nothing to finish
    spec = resolve_spec("s4", tmp_path, "pointnav,swp10", "1", "smoke")
    cell = spec.cells()[1]

    def result(stage: int) -> RunResult:
        return RunResult(cell, "run-a", tmp_path, {"train": {"curriculum": short | {"stage": stage}}}, final_stage=6)

    (note,) = unfinished_note([result(5)])
    assert note.startswith("**Curriculum not finished:** run-a (stage 5 of 6 after 16,674 episodes).")
    assert unfinished_note([result(6)]) == []


def _study_argv(root: Path) -> list[str]:
    return [
        "study",
        "tiny",
        "--curricula",
        "pointnav,wp2",
        "--seeds",
        "2",
        "--preset",
        "smoke",
        "--data-root",
        str(root),
    ]


def _wait_for(cond, guard: float, what: str, proc: subprocess.Popen | None = None) -> None:
    """Poll ``cond`` until true; ``guard`` seconds (scaled to ASTARNAV_TEST_TIMEOUT) is a hang guard."""
    t0, limit = time.time(), guard_s(guard)
    while not cond():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the study exited (code {proc.returncode}) before {what}")
        if time.time() - t0 > limit:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.5)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/stat").read_text().split()[2] if Path(f"/proc/{pid}/stat").exists() else "X"
    return status not in ("Z", "X")


def _child_pids(root: Path) -> list[int]:
    """Processes whose command line names this study's data root (the study's runs)."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and str(root) in (proc / "cmdline").read_bytes().decode(errors="replace"):
                pids.append(int(proc.name))
        except OSError:
            continue
    return pids


@pytest.mark.slow
def test_tiny_study_killed_and_resumed_matches_its_runs(tmp_path, capsys):
    """A real study (smoke preset, PointNav and WP-2 x 2 seeds, rendered evaluation) killed in its second run."""
    root = tmp_path / "data"
    runs = root / "runs"
    names = [f"pointnav-{c}-quantico-0-smoke-s{s}" for s in (0, 1) for c in ("pointnav", "wp2")]  # run order
    proc = subprocess.Popen(
        [sys.executable, "-m", "benchmark.cli", *_study_argv(root)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=Path(__file__).parents[1],
    )
    try:
        _wait_for(lambda: (runs / names[0] / "metrics.json").is_file(), 600, "the first run to finish", proc)
        _wait_for(lambda: (runs / names[1] / "config.json").is_file(), 300, "the second run to start", proc)
        first = (runs / names[0] / "metrics.json").stat().st_mtime_ns
        children = [p for p in _child_pids(root) if p != proc.pid]
        assert children, "the study's run is a child process"
        proc.send_signal(signal.SIGKILL)  # no clean-up at all: the runs must still stop, and resume later
        proc.wait(guard_s(30))
        _wait_for(lambda: not any(_alive(p) for p in children), 60, "the killed study's runs to stop")
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (runs / names[1] / "metrics.json").exists()

    archive = tmp_path / "kept"
    assert cli_main([*_study_argv(root), "--archive", str(archive)]) == 0
    out = capsys.readouterr().out
    assert (runs / names[0] / "metrics.json").stat().st_mtime_ns == first  # reused, not run again
    folder = root / "studies" / "tiny"
    for f in ("results.csv", "table.md", "curves.png", "paths.png", "index.html"):
        assert (folder / f).is_file() and (folder / f).stat().st_size > 0, f
    metrics = {n: json.loads((runs / n / "metrics.json").read_text()) for n in names}
    with open(folder / "results.csv") as fh:
        rows = {r["run"]: r for r in csv.DictReader(fh)}
    assert set(rows) == set(names)
    for n in names:
        assert float(rows[n]["spl"]) == pytest.approx(metrics[n]["test"]["spl"], abs=1e-4)
        assert float(rows[n]["success"]) == pytest.approx(metrics[n]["test"]["success"], abs=1e-4)
        assert int(rows[n]["train_steps"]) == metrics[n]["train"]["steps"]
        assert (runs / n / "history.csv").is_file()
    table = (folder / "table.md").read_text()
    for cur in ("pointnav", "wp2"):
        spl = [metrics[n]["test"]["spl"] for n in names if f"-{cur}-" in n]
        line = next(ln for ln in table.splitlines() if ln.startswith(f"| {cur} |"))
        assert f"{np.mean(spl):.3f} ± {t_interval(spl).half:.3f}" in line, line
    assert "| wp2 | 2 A* waypoints |" in table and "p = " in table  # WP-N tested with its waypoints; paired test
    assert [metrics[n]["test_waypoints"] for n in names] == [0, 2, 0, 2]
    from leaderboard import Store

    with Store.open(root) as store:
        waypoints = {s["name"]: s["manifest"]["eval_waypoints"] for s in store.submissions()}
    assert [waypoints[n] for n in names] == [0, 2, 0, 2]  # the board ranks WP-N entries apart
    assert "tiny" in out and str(folder / "curves.png") in out
    assert cli_main([*_study_argv(root)[:2], "--seeds", "3", "--data-root", str(root)]) == 2  # other settings
    assert "--seeds 0,1, not 0,1,2" in capsys.readouterr().err
    assert_reports_a_real_study(root, metrics, tmp_path / "results.md")  # benchmark report on this study
    assert_archive_continues_the_study(root, archive, names, tmp_path / "other-machine", capsys)


def _board(root: Path) -> dict[str, tuple[str, list[float]]]:
    """Each entry's checkpoint sha256 and per-episode SPL, by name."""
    from leaderboard import Store

    with Store.open(root) as store:
        return {
            s["name"]: (s["checkpoint_sha256"], [e["spl"] for e in store.episodes(s["id"])])
            for s in store.submissions()
        }


def assert_archive_continues_the_study(
    root: Path, archive: Path, names: list[str], root2: Path, capsys: pytest.CaptureFixture
) -> None:
    """The archive names no machine path, and a new data root given only it restores the whole study: the same
    runs, the same leaderboard entries, the same table, and nothing trained again."""
    for path in [p for p in archive.rglob("*") if p.is_file()]:
        data = gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()
        assert str(root).encode() not in data, f"{path} names the data root"
    assert not list(archive.rglob("*.pt")), "no checkpoint kept for rows no transfer run starts from"
    assert cli_main(["study", "tiny", "--archive", str(archive), "--data-root", str(root2)]) == 0  # no settings
    out = capsys.readouterr().out
    assert "0 to resume, 0 to start" in out and out.count("restored run ") == len(names)
    assert out.count("restored baseline entry ") == 2  # random and the A* oracle: the board's headroom
    for n in names:
        a, b = (portable(json.loads((r / "runs" / n / "metrics.json").read_text()), r) for r in (root, root2))
        assert a == b, n
        assert (root2 / "runs" / n / "history.csv").read_bytes() == (root / "runs" / n / "history.csv").read_bytes()
    old, new = _board(root), _board(root2)
    assert set(names) < set(old) and old == new  # the runs' entries and the baselines beside them
    table = (root / "studies/tiny/table.md").read_text().replace(str(root), str(root2))
    assert (root2 / "studies/tiny/table.md").read_text() == table
    root3 = root2.with_name("report-only")  # --report restores first: never an empty table over the archive's
    assert cli_main(["study", "tiny", "--archive", str(archive), "--report", "--data-root", str(root3)]) == 0
    capsys.readouterr()
    assert (
        (archive / "table.md").read_text()
        == table.replace(str(root2), str(root3))
        == (root3 / "studies/tiny/table.md").read_text()
    )
    assert cli_main(["study", "other", "--archive", str(archive), "--data-root", str(root2)]) == 2
    assert "holds study 'tiny', not 'other'" in capsys.readouterr().err


def test_a_study_on_cuda_is_refused_without_a_gpu_and_spreads_its_runs_over_the_gpus(tmp_path, capsys, monkeypatch):
    import torch

    from benchmark.study.runner import RunCell, least_busy_gpu, run_argv

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert cli_main(["study", "s", "--device", "cuda", "--data-root", str(tmp_path)]) == 2
    assert "torch sees no CUDA GPU" in capsys.readouterr().err
    assert not (tmp_path / "studies").exists()
    assert [least_busy_gpu(busy, 2) for busy in ([], [0], [0, 1], [1], [0, 0, 1])] == [0, 1, 0, 0, 1]
    spec = resolve_spec("s", tmp_path, "pointnav", "1", "smoke", None, None)
    for status in ("new", "resume"):
        argv = run_argv(spec, RunCell(spec.cells()[0], "r", status), tmp_path, "cuda")
        assert argv[argv.index("--device") + 1] == "cuda"


def test_an_archived_baseline_the_board_cannot_take_is_named_and_the_boards_own_stays(tmp_path, monkeypatch):
    from benchmark.study.archive import BASELINE_DIR, exported_entry, restore_baselines, write_entry
    from leaderboard import Store, benchmarks
    from leaderboard.schema import METRICS

    rows = [{"episode_id": str(i), **dict.fromkeys(METRICS, 0.25)} for i in range(2)]

    def board(root: Path, sha: str | None) -> Store:
        store = Store.open(root)
        store.register_benchmark("bench-v1", "quantico-0", "episodes.json.gz", "e" * 64, 2, {"max_steps": 500})
        if sha:
            store.add_submission("random", sha, "bench-v1", "e" * 64, {"agent_kind": "random"}, rows, 1.0)
        return store

    archive = tmp_path / "kept" / BASELINE_DIR / "bench-v1-random.json.gz"
    with board(tmp_path / "study", "a" * 64) as store:
        write_entry(archive, exported_entry(store, store.submissions()[0]), tmp_path / "study")
    monkeypatch.setattr(benchmarks, "prepare_benchmark", lambda *a, **k: None)  # the episode file is not made here
    board(tmp_path / "fresh", None).close()
    assert restore_baselines(archive.parents[1], tmp_path / "fresh") == ["restored baseline entry bench-v1-random"]
    assert restore_baselines(archive.parents[1], tmp_path / "fresh") == []  # already there: nothing to say
    with Store.open(tmp_path / "fresh") as store:
        assert [(s["name"], s["checkpoint_sha256"]) for s in store.submissions()] == [("random", "a" * 64)]
        assert [e["spl"] for e in store.episodes(store.submissions()[0]["id"])] == [0.25, 0.25]
    board(tmp_path / "other", "b" * 64).close()  # its own random entry, another version
    (line,) = restore_baselines(archive.parents[1], tmp_path / "other")
    assert line.startswith("baseline entry bench-v1-random not restored: ")
    with Store.open(tmp_path / "other") as store:
        assert [s["checkpoint_sha256"] for s in store.submissions()] == ["b" * 64]


def test_an_archived_vae_whose_training_stopped_midway_is_not_restored_and_its_runs_are_refused(tmp_path):
    """Older versions wrote a VAE's interim checkpoints at its path, so an interrupted training left a file the
    study then read as trained. The archive neither keeps nor restores one, and refuses runs that read it."""
    from agents.perception import TwinVAE, make_config, save_checkpoint
    from benchmark.study.archive import check_trained

    archive = tmp_path / "kept"
    vae = archive / "scenes" / "home-0" / "vae" / "cpu.safetensors"
    vae.parent.mkdir(parents=True)
    save_checkpoint(vae, TwinVAE(make_config("cpu", width=32, iterations=600)), {"iteration": 200})
    assert check_trained(archive, vae, "home-0/cpu.safetensors") is False  # no run read it: skipped
    run = archive / "runs" / "pointnav-pointnav-home-0-cpu-s0"
    run.mkdir(parents=True)
    write_json(run / "config.json", {"vae": "${DATA_ROOT}/scenes/home-0/vae/cpu.safetensors"})
    with pytest.raises(StudyError, match=r"iteration 200 of 600.*pointnav-pointnav-home-0-cpu-s0"):
        check_trained(archive, vae, "home-0/cpu.safetensors")
    save_checkpoint(vae, TwinVAE(make_config("cpu", width=32, iterations=600)), {"iteration": 600})
    assert check_trained(archive, vae, "home-0/cpu.safetensors") is True
