"""``benchmark study --homes``: a grid per number of training homes, tested on a benchmark of homes none of them
trained in (the shape of the generalisation study on ``pointnav-unseen-v1``, on cheap procedural homes); its
settings, refusals, table, figure and archive, and one real smoke study of 1 and 2 homes."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from astarnav_core.atomic import write_json
from benchmark.cli import main as cli_main
from benchmark.study import StudyError, resolve_spec
from benchmark.study.homes import HomesError, parse_homes
from benchmark.study.homes_report import homes_points, homes_rows, plot_homes
from benchmark.study.report import RunResult, describe
from benchmark.study.runner import RunCell, cell_config, cell_settings, run_argv
from benchmark.study.spec import save_spec
from benchmark.study.twins import run_settings
from leaderboard import BenchmarkDef
from leaderboard.benchmarks import _BENCHMARKS, register_benchmark_def
from leaderboard.held_out import HeldOutHome

HOMES = ("quantico-95", "quantico-96")
BENCH = BenchmarkDef("unseen-st-v1", HOMES[0], "quantico", 95, n_episodes=1, episode_seed=4, held_out_homes=HOMES)


@pytest.fixture(scope="module", autouse=True)
def registered():
    register_benchmark_def(BENCH)
    yield
    _BENCHMARKS.pop(BENCH.name)


def homes_spec(root, **given):
    opts = dict(curricula="pointnav,swp10", seeds="1", preset="smoke", scene="quantico-1", homes="1,2")
    return resolve_spec("gen", root, **(opts | {"benchmark": BENCH.name} | given))


def test_each_home_count_is_a_grid_of_ordinary_runs_tested_on_the_benchmark(tmp_path):
    spec = homes_spec(tmp_path, lattice_spacing=0.5)
    assert spec.homes == (1, 2) and spec.benchmark == BENCH.name
    cells = spec.cells()
    assert [(c.label, c.training) for c in cells] == [
        ("pointnav x1", ("quantico-1",)),
        ("swp10 x1", ("quantico-1",)),
        ("pointnav x2", ("quantico-1", "quantico-2")),
        ("swp10 x2", ("quantico-1", "quantico-2")),
    ]
    names = [spec.run_name(c) for c in cells]
    assert names[0] == f"pointnav-pointnav-quantico-1-smoke-s0-l0.5-on-{BENCH.name}"
    assert names[3] == f"pointnav-swp10-quantico-1-2-smoke-s0-l0.5-on-{BENCH.name}"  # run's --scenes label
    argv = run_argv(spec, RunCell(cells[3], names[3], "new"), tmp_path)
    assert argv[argv.index("--scenes") + 1] == "quantico:1-2" and "--scene" not in argv
    assert argv[argv.index("--benchmark") + 1] == BENCH.name and argv[argv.index("--lattice-spacing") + 1] == "0.5"
    one = run_argv(spec, RunCell(cells[0], names[0], "new"), tmp_path)
    assert one[one.index("--scene") + 1] == "quantico-1" and "--scenes" not in one
    same = resolve_spec("same", tmp_path, "pointnav", "1", "smoke", scenes="quantico:1-2", benchmark=BENCH.name)
    assert (same.scene, same.homes) == ("quantico-1", (2,))
    unseen = resolve_spec("u", tmp_path, scene="gibson-quantico-0", homes="16", benchmark="pointnav-unseen-v1")
    assert unseen.run_name(unseen.cells()[-1]) == "pointnav-fwp-gibson-quantico-0-15-cpu-s2-on-unseen-v1"  # <= 64
    plain = resolve_spec("plain", tmp_path, "pointnav", "1", "smoke")  # a study without homes names runs as before
    assert plain.run_name(plain.cells()[0]) == "pointnav-pointnav-quantico-0-smoke-s0"


def test_a_studys_curriculum_scale_is_every_runs_and_named(tmp_path):
    spec = resolve_spec("big", tmp_path, "swp10", "1", "cpu", scene="gibson-pleasant-0", curriculum_scale=0.12)
    cell = spec.cells()[0]
    assert spec.run_name(cell) == "pointnav-swp10-gibson-pleasant-0-cpu-s0-c0.12"
    argv = run_argv(spec, RunCell(cell, spec.run_name(cell), "new"), tmp_path)
    assert argv[argv.index("--curriculum-scale") + 1] == "0.12" and "--lattice-spacing" not in argv
    cfg = cell_config(spec, cell)
    assert cfg.preset.curriculum_scale == 0.12 and cfg.preset.lattice_spacing == 0.1
    assert cell_settings(spec, cell)["curriculum_scale"] == run_settings(cfg)["curriculum_scale"] == 0.12
    assert "preset cpu, curriculum scale 0.12," in describe(spec, [])[0]
    save_spec(spec, tmp_path)
    with pytest.raises(StudyError, match="was made with --curriculum-scale 0.12"):
        resolve_spec("big", tmp_path, curriculum_scale=0.2)
    with pytest.raises(StudyError, match="--curriculum-scale: curriculum scale -1.0 must be a positive number"):
        resolve_spec("neg", tmp_path, curriculum_scale=-1.0)


def test_bad_homes_are_refused_with_the_reason(tmp_path):
    for text in ("0", "1,1", "two", ""):
        with pytest.raises(HomesError, match="--homes"):
            parse_homes(text)
    assert parse_homes("16,1,4") == (1, 4, 16)
    with pytest.raises(HeldOutHome, match="home quantico-95 is held out by benchmark unseen-st-v1"):
        homes_spec(tmp_path, scene="quantico-94", homes="1,2")  # 94 and 95: the second is a test home
    with pytest.raises(HomesError, match="no FAMILY-SEED home"):
        homes_spec(tmp_path, scene="my-lab")
    with pytest.raises(HomesError, match="consecutive seeds of one family"):
        resolve_spec("x", tmp_path, scenes="quantico-1,quantico-5", benchmark=BENCH.name)
    with pytest.raises(StudyError, match="without --scene and --homes"):
        resolve_spec("x", tmp_path, scenes="quantico:1-2", scene="quantico-1")
    with pytest.raises(StudyError, match="give it without --benchmark, or with --homes"):
        resolve_spec("x", tmp_path, "swp10", "1", "smoke", transfer=True, benchmark=BENCH.name)
    with pytest.raises(HeldOutHome, match="home quantico-95 is held out"):  # the transfer home: the next seed
        homes_spec(tmp_path, scene="quantico-93", homes="1,2", curricula="swp10", transfer=True)
    save_spec(homes_spec(tmp_path), tmp_path)
    with pytest.raises(StudyError, match="was made with --homes 1,2, not 1,4"):
        homes_spec(tmp_path, homes="1,4")
    with pytest.raises(StudyError, match="was made with --lattice-spacing"):
        homes_spec(tmp_path, lattice_spacing=0.3)


def test_cli_names_a_bad_benchmark_in_one_line(tmp_path, capsys):
    argv = ["study", "g", "--homes", "1,2", "--scene", "quantico-1", "--benchmark", "nowhere-v1"]
    assert cli_main([*argv, "--data-root", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unknown benchmark 'nowhere-v1'" in err
    assert not (tmp_path / "studies").exists()


def finished(cell, spl, home_spl):
    """A finished run with these per-episode SPLs on the test homes and this SPL on its training homes."""
    eps = [{"spl": v, "success": float(v > 0), "softspl": v} for v in spl]
    test = {k: float(np.mean([e[k] for e in eps])) for k in ("spl", "success", "softspl")}
    homes = {h: {"spl": home_spl, "success": 1.0, "episodes": 2} for h in cell.training}
    return RunResult(cell, cell.label, None, {"test": test, "test_episodes": eps, "test_homes": homes})


def test_table_pairs_within_a_home_count_and_against_one_home(tmp_path):
    spec = homes_spec(tmp_path)
    c = {(cell.homes, cell.curriculum): cell for cell in spec.cells()}
    results = [
        finished(c[1, "pointnav"], [0.2, 0.4] * 30, 0.9),
        finished(c[1, "swp10"], [0.2, 0.4] * 30, 0.8),
        finished(c[2, "pointnav"], [0.6, 0.8] * 30, 0.7),
    ]
    rows = {(r[0], r[1]): r for r in homes_rows(spec, results)}
    assert rows["1", "pointnav"][3] == "0.300" and rows["1", "pointnav"][5] == "0.900"
    assert rows["1", "swp10"][6].startswith("+0.000") and rows["1", "swp10"][7] == "not distinguishable from PointNav"
    assert rows["2", "pointnav"][8].startswith("+0.400 [") and rows["2", "pointnav"][9] == "beats 1 home"
    assert rows["2", "swp10"][2] == "0/1" and rows["2", "swp10"][3] == "-"  # not finished: the row still reads
    points = homes_points(results)
    assert [(p.curriculum, p.homes) for p in points] == [("pointnav", 1), ("swp10", 1), ("pointnav", 2)]
    out = plot_homes(points, tmp_path / "homes.png", "gen")
    assert out.stat().st_size > 10_000
    with_oracle = plot_homes(points, tmp_path / "oracle.png", "gen", oracle=0.99)  # the ceiling, a grey line
    assert with_oracle.read_bytes() != out.read_bytes()
    from benchmark.study.study import benchmark_oracle

    assert benchmark_oracle(BENCH.name, tmp_path) is None  # no board yet: no line


def history(level: float, episodes: int = 400) -> dict[str, list[float]]:
    """A training history whose SPL climbs linearly to ``level`` over ``episodes`` final-goal episodes."""
    spl = list(np.linspace(0.0, level, episodes))
    return {"episode": list(range(1, episodes + 1)), "spl": spl, "success": spl, "stage": [0.0] * episodes}


def test_transfer_fine_tunes_the_smallest_and_largest_counts_in_a_home_none_trained_in(tmp_path):
    spec = homes_spec(tmp_path, homes="1,2,4", curricula="pointnav,swp10", transfer=True)
    cells = spec.transfer_cells()
    assert [(c.label, c.task, c.scene, c.init_from) for c in cells] == [
        ("tl-swp10 x1", "pointnav_tl", "quantico-5", "swp10 x1"),
        ("tl-swp10 x4", "pointnav_tl", "quantico-5", "swp10 x4"),
        ("scratch-swp10", "pointnav", "quantico-5", None),
        ("scratch-pointnav", "pointnav", "quantico-5", None),
    ]
    assert [spec.run_name(c) for c in cells] == [  # tested in their own home, not on --benchmark
        "pointnav_tl-swp10-quantico-5-smoke-s0-from-x1",
        "pointnav_tl-swp10-quantico-5-smoke-s0-from-x4",
        "pointnav-swp10-quantico-5-smoke-s0",
        "pointnav-pointnav-quantico-5-smoke-s0",
    ]
    argv = run_argv(spec, RunCell(cells[1], spec.run_name(cells[1]), "new", init="src"), tmp_path)
    assert "--benchmark" not in argv and argv[argv.index("--init") + 1] == "src"
    from benchmark.study.homes_report import transfer_rows

    tl1, tl4, scratch = (
        finished(cells[0], [0.5] * 40, 0.0),
        finished(cells[1], [0.9] * 40, 0.0),
        finished(cells[2], [0.5, 0.7] * 20, 0.0),
    )
    tl1.history, tl4.history, scratch.history = history(0.6), history(0.9), history(0.6)
    scratch.final_stage = 1  # a scratch run that never reached its curriculum's final stage has no final SPL
    assert {r[0]: r[6] for r in transfer_rows(spec, [tl1, tl4, scratch])} == dict.fromkeys(
        (c.label for c in cells), "-"
    )  # scratch-pointnav has not finished: its row reads "-" throughout
    for run in (tl1, tl4, scratch):
        run.final_stage = 0
    rows = {r[0]: r for r in transfer_rows(spec, [tl1, tl4, scratch])}
    assert rows["scratch-swp10"][4] == "reference" and rows["scratch-swp10"][6] != "not reached"
    assert rows["tl-swp10 x4"][5] == "beats scratch" and rows["tl-swp10 x1"][5] == "below scratch"
    level = float(np.mean(np.linspace(0.0, 0.6, 400)[-200:]))  # scratch's final 200-episode SPL
    first = next(k for k in range(200, 401) if np.mean(np.linspace(0.0, 0.9, 400)[k - 200 : k]) >= level)
    assert rows["tl-swp10 x4"][6] == f"{first:,}" and int(rows["tl-swp10 x4"][6]) < int(rows["scratch-swp10"][6])
    assert rows["tl-swp10 x4"][7] == "-"  # no run folder at hand: its VAE is not named
    tl4.history = {**history(0.9), "spl": [0.9] * 400}  # at scratch's level from its first goal-alone episodes
    rows = {r[0]: r for r in transfer_rows(spec, [tl1, tl4, scratch])}
    assert rows["tl-swp10 x4"][6] == "200 (at once: its first 200 goal-alone episodes)"
    from benchmark.study.homes_report import transfer_section

    (line,) = transfer_section(spec, [tl1, tl4, scratch])[2:]  # scratch-pointnav not finished: no line of it
    assert line.startswith("tl-swp10 x4 against tl-swp10 x1 (paired): +0.400 [+0.400, +0.400], p = ")
    assert line.endswith(", beats tl-swp10 x1.")


def test_the_transfer_table_shows_each_runs_vae_against_the_mean_image(tmp_path):
    """TL-SWP and scratch read different VAEs (fine-tuned against trained there): each row shows its VAE's
    held-out errors beside the mean image's, read from the VAE the run's config names."""
    from agents.perception.checkpoint import save_checkpoint
    from agents.perception.config import VAE_PRESETS
    from agents.perception.model import TwinVAE
    from benchmark.study.homes_report import vae_errors

    held = {"rgb_mse": 0.0076, "rgb_mean_image_mse": 0.0178, "depth_mse": 0.0164, "depth_mean_image_mse": 0.0133}
    vae = tmp_path / "scenes" / "home" / "vae" / "smoke.safetensors"
    vae.parent.mkdir(parents=True)
    save_checkpoint(vae, TwinVAE(VAE_PRESETS["cpu"].replace(iterations=40)), {"iteration": 40, "held_out": held})
    run_dir = tmp_path / "runs" / "scratch"
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"vae": str(vae)}))
    cell = homes_spec(tmp_path, transfer=True).transfer_cells()[2]
    assert vae_errors(RunResult(cell, "scratch", run_dir, {})) == "0.0076 / 0.0164 (0.0178 / 0.0133)"
    vae.unlink()
    assert vae_errors(RunResult(cell, "scratch", run_dir, {})) == "-"  # a VAE not at hand is not guessed


@pytest.mark.slow
def test_a_smoke_homes_study_trains_one_and_two_homes_and_ranks_them_on_the_benchmark(tmp_path, capsys):
    root, archive = tmp_path / "data", tmp_path / "archive"
    for where in (root, tmp_path / "other"):  # the study's runs are child processes: the data root defines it
        write_json(where / "benchmarks" / f"{BENCH.name}.json", dataclasses.asdict(BENCH))
    argv = ["study", "gen", "--preset", "smoke", "--curricula", "swp10", "--seeds", "1", "--scene", "quantico-1"]
    argv += ["--homes", "1,2", "--benchmark", BENCH.name, "--transfer", "--archive", str(archive), "--jobs", "2"]
    assert cli_main([*argv, "--data-root", str(root)]) == 0
    out = capsys.readouterr().out
    assert "preparing quantico-1, quantico-2 ahead on an idle core" in out  # beside the 1-home run
    assert "preparing quantico-3 ahead on an idle core" in out  # the transfer home, beside the 2-home run
    assert "| 1 | swp10 | 1/1 |" in out and "| 2 | swp10 | 1/1 |" in out and "homes: " in out
    assert "| tl-swp10 x2 | best swp10 x2 run |" in out and "| scratch-swp10 | random policy |" in out
    run_two = root / "runs" / f"pointnav-swp10-quantico-1-2-smoke-s0-on-{BENCH.name}"
    two = json.loads((run_two / "metrics.json").read_text())
    assert [e["episode_id"] for e in two["test_episodes"]] == [f"{h}/0" for h in HOMES]
    assert {h: m["episodes"] for h, m in two["test_homes"].items()} == {"quantico-1": 1, "quantico-2": 1}
    assert (root / "studies" / "gen" / "homes.png").is_file() and (archive / "homes.png").is_file()
    assert [p.name for p in (archive / "vaes").iterdir()] == ["smoke-quantico-1-2.safetensors"]
    other = tmp_path / "other"  # a new machine: everything restored from the archive, nothing trained again
    assert cli_main(["study", "gen", "--archive", str(archive), "--data-root", str(other)]) == 0
    out = capsys.readouterr().out
    assert "restored VAE smoke-quantico-1-2.safetensors" in out and "2 finished, 0 to resume, 0 to start" in out
    assert "4 finished, 0 to resume, 0 to start" in out  # the transfer runs too
    tl2 = json.loads((root / "runs" / "pointnav_tl-swp10-quantico-3-smoke-s0-from-x2" / "config.json").read_text())
    assert tl2["init"].startswith(str(run_two / "checkpoints"))
    assert tl2["vae"].endswith("quantico-3/vae/smoke-from-smoke-quantico-1-2.safetensors")
    from agents.perception.checkpoint import read_vae_info

    assert read_vae_info(tl2["vae"])["init"] == "vaes/smoke-quantico-1-2.safetensors"  # not the data root's name


def test_the_archive_keeps_each_home_sets_vae_before_its_caches_are_built(tmp_path, monkeypatch):
    """A machine lost while a 16-home set's caches are built (hours) loses the caches, not the VAE."""
    from benchmark.study import study as study_mod

    order = []

    def prepare(spec, root, cell, jobs, vae_ready=None):
        order.append(f"vae x{cell.homes}")
        vae_ready()
        order.append(f"caches x{cell.homes}")

    monkeypatch.setattr(study_mod, "prepare_shared", prepare)
    monkeypatch.setattr(study_mod, "execute_cells", lambda spec, group, *a, **k: order.append(len(group)) or [])
    spec = homes_spec(tmp_path)
    cells = [RunCell(c, spec.run_name(c), "new") for c in spec.cells()]
    assert study_mod._run_phase(spec, tmp_path, cells, 1, False, "cpu", 0, lambda: order.append("kept")) == []
    assert order == ["vae x1", "kept", "caches x1", 2, "vae x2", "kept", "caches x2", 2]


def test_a_saved_homes_study_narrows_to_fewer_counts_only_while_the_dropped_cells_have_no_runs(tmp_path):
    """A grid the budget cannot finish ends on fewer home counts; its transfer moves to the largest one kept."""
    from benchmark.rundir import run_path
    from benchmark.study.archive import open_archive

    spec = homes_spec(tmp_path, homes="1,2,4", transfer=True)
    save_spec(spec, tmp_path)
    x4 = spec.run_name(next(c for c in spec.cells() if c.homes == 4))
    run_path(tmp_path, x4).mkdir(parents=True)
    with pytest.raises(StudyError, match=f"--homes 1,2: data root .* has 1 run.*first: {x4}.*keep --homes 1,2,4"):
        resolve_spec("gen", tmp_path, homes="1,2")
    run_path(tmp_path, x4).rmdir()
    narrowed = resolve_spec("gen", tmp_path, homes="1,2")
    assert narrowed.homes == (1, 2) and narrowed.transfer and narrowed.cells() == spec.cells()[:4]
    assert [(c.label, c.scene) for c in narrowed.transfer_cells()][:2] == [
        ("tl-swp10 x1", "quantico-3"),
        ("tl-swp10 x2", "quantico-3"),
    ]
    with pytest.raises(StudyError, match="was made with --homes 1,2,4, not 1,2,4,8"):
        resolve_spec("gen", tmp_path, homes="1,2,4,8")  # more counts: only a new study name
    archive = open_archive(tmp_path / "archive", spec)
    write_json(archive / "study.json", spec.to_dict())
    (archive / "runs" / x4).mkdir(parents=True)
    with pytest.raises(StudyError, match=f"--archive .* has 1 run.*first: {x4}"):
        open_archive(archive, narrowed)
    (archive / "runs" / x4).rmdir()
    assert open_archive(archive, narrowed) == archive


def test_a_row_that_becomes_a_transfer_source_is_archived_again_with_its_checkpoint(tmp_path):
    from benchmark.rundir import run_path
    from benchmark.study.archive import archived

    wide = homes_spec(tmp_path, homes="1,2,4", transfer=True)
    narrow = dataclasses.replace(wide, homes=(1, 2))
    cell = next(c for c in wide.cells() if c.label == "swp10 x2")
    name = wide.run_name(cell)
    write_json(run_path(tmp_path, name) / "manifest.json", {"checkpoint": "checkpoints/model_9.pt"})
    write_json(tmp_path / "archive" / "runs" / name / "metrics.json", {})
    assert archived(tmp_path / "archive", wide, tmp_path, cell)  # no transfer starts from x2 of 1,2,4
    assert archived(tmp_path / "archive", narrow, tmp_path, cell)  # x2 is a source now, but no checkpoint to add
    (run_path(tmp_path, name) / "checkpoints").mkdir()
    (run_path(tmp_path, name) / "checkpoints" / "model_9.pt").write_bytes(b"ckpt")
    assert not archived(tmp_path / "archive", narrow, tmp_path, cell)  # the data root has it: saved again
    (tmp_path / "archive" / "runs" / name / "checkpoints").mkdir()
    (tmp_path / "archive" / "runs" / name / "checkpoints" / "model_9.pt").write_bytes(b"ckpt")
    assert archived(tmp_path / "archive", narrow, tmp_path, cell)


def test_a_best_transfer_source_without_its_checkpoint_is_trained_again_before_the_transfer(tmp_path):
    """Runs restored from an archive made before ``--transfer`` kept checkpoints: the best one is trained again
    (here it then ranks below the other seed, which has its checkpoint, and that one is the source)."""
    from benchmark.rundir import run_path
    from benchmark.study.study import transfer_sources

    spec = homes_spec(tmp_path, seeds="2", transfer=True)
    runs = {c.label + f"/s{c.seed}": spec.run_name(c) for c in spec.cells() if c.curriculum == "swp10"}

    def finish(name, spl, checkpoint=True):
        write_json(run_path(tmp_path, name) / "metrics.json", {"test": {"spl": spl, "success": spl}})
        write_json(run_path(tmp_path, name) / "manifest.json", {"checkpoint": "checkpoints/model_9.pt"})
        if checkpoint:
            (run_path(tmp_path, name) / "checkpoints").mkdir(exist_ok=True)
            (run_path(tmp_path, name) / "checkpoints" / "model_9.pt").write_bytes(b"w")

    finish(runs["swp10 x1/s0"], 0.5)
    finish(runs["swp10 x1/s1"], 0.7, checkpoint=False)  # the best x1 run, restored without its checkpoint
    finish(runs["swp10 x2/s0"], 0.6)
    finish(runs["swp10 x2/s1"], 0.4, checkpoint=False)  # not a best run: left alone
    trained = []

    def phase(cells):
        trained.extend((c.name, c.status) for c in cells)
        for c in cells:
            finish(c.name, 0.45)  # trained again, it now ranks below seed 0
        return []

    best, retrained, failures = transfer_sources(spec, tmp_path, phase)
    assert trained == [(runs["swp10 x1/s1"], "restart")] and [c.name for c in retrained] == [runs["swp10 x1/s1"]]
    assert failures == [] and {k: b.run for k, b in best.items()} == {
        "swp10 x1": runs["swp10 x1/s0"],
        "swp10 x2": runs["swp10 x2/s0"],
    }
    finish(runs["swp10 x2/s0"], 0.6, checkpoint=False)
    (run_path(tmp_path, runs["swp10 x2/s0"]) / "checkpoints" / "model_9.pt").unlink()
    best, retrained, failures = transfer_sources(spec, tmp_path, lambda cells: ["failed"])
    assert failures == ["failed"] and [c.name for c in retrained] == [runs["swp10 x2/s0"]]
