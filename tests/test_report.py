"""``benchmark report``: docs/results.md from runs, studies and the leaderboard store, with commands and machine."""

from __future__ import annotations

import csv
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from astarnav_core.atomic import write_json
from benchmark.cli import main as cli_main
from benchmark.machine import Machine, cpu_model, this_machine
from benchmark.results_doc import GENERATED, machines_line, run_command
from benchmark.study.report import CSV_FIELDS
from benchmark.study.spec import StudySpec, save_spec
from benchmark.study.stats import t_interval
from leaderboard.store import Store

BENCH = "pointnav-quantico-v1"
CPU_PRESET = {"name": "cpu", "budget": 2_500_000, "obs": "cached"}


def png(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(path)


def write_run(root: Path, name: str, cfg: dict, test: dict, figures: bool = True, machine: dict | None = None) -> None:
    """A finished run's folder as ``benchmark run`` writes it: config.json, metrics.json (``machine``: where it
    ran, left out as runs made before it was recorded), its figures."""
    folder = root / "runs" / name
    write_json(folder / "config.json", {"name": name, "env_id": "PointNav-v1", "nproc": 1, "init": None, **cfg})
    metrics = {
        "test": {**test, "episodes": 500.0},
        "test_waypoints": 0,
        "test_episodes": [],
        "train": {"steps": cfg["budget"], "episodes": 33_204, "processes": 1},
        "seconds": {"prepare": 60.0, "train": 1200.0, "eval": 400.0, "total": 1660.0},
        "leaderboard": {"benchmark": BENCH, "status": "ranked", "entries": 3},
    } | ({"machine": machine} if machine else {})
    write_json(folder / "metrics.json", metrics)
    if figures:
        png(folder / "training_curve.png")
        png(folder / "trajectories.png")


def write_study(root: Path) -> None:
    """A study folder: study.json (its settings) and results.csv (one row per run), with its figures."""
    spec = StudySpec("tiny", ("pointnav", "wp2"), (0, 1), "smoke", 2048)
    save_spec(spec, root)
    rows = []
    for seed, (spl_a, spl_b) in enumerate(((0.5, 0.8), (0.7, 0.9))):
        for curriculum, spl in (("pointnav", spl_a), ("wp2", spl_b)):
            run = f"pointnav-{curriculum}-quantico-0-smoke-s{seed}"
            row = dict.fromkeys(CSV_FIELDS, "")
            row.update(curriculum=curriculum, seed=seed, run=run, preset="smoke", budget=2048, spl=spl)
            row.update(success=1.0, softspl=spl, test_episodes=2, train_steps=2048, train_episodes=13, wall_min=1.5)
            row["test_waypoints"] = 2 if curriculum == "wp2" else 0
            rows.append(row)
            write_run(root, run, {"task": "pointnav", "curriculum": curriculum, "scene": "quantico-0", "seed": seed,
                                  "budget": 2048, "preset": {"name": "smoke", "budget": 2048}},
                      {"spl": spl, "success": 1.0, "softspl": spl}, figures=False)  # fmt: skip
    folder = root / "studies" / "tiny"
    with (folder / "results.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, CSV_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    png(folder / "curves.png")


def write_board(root: Path) -> None:
    """Two entries of one benchmark through the store's own API."""
    with Store.open(root) as store:
        store.register_benchmark(BENCH, "quantico-0", "episodes.json.gz", "e" * 64, 4, {"max_steps": 500})
        for k, (name, spl) in enumerate((("policy-a", 0.8), ("random", 0.0))):
            rows = [
                {"episode_id": str(i), "success": float(spl > 0), "spl": spl, "softspl": spl, "distance_to_goal": 1.0,
                 "path_length": 3.0, "steps": 40.0, "collisions": 0.0, "geodesic_distance": 3.0}
                for i in range(4)
            ]  # fmt: skip
            store.add_submission(name, f"{k:064x}", BENCH, "e" * 64, {"agent_kind": "policy"}, rows, 1.0)


@pytest.fixture
def root(tmp_path):
    root = tmp_path / "data"
    cfg = {"task": "pointnav", "curriculum": "swp10", "scene": "quantico-0", "seed": 0, "budget": 2_500_000}
    write_run(root, "pointnav-swp10-quantico-0-cpu-s0", {**cfg, "preset": CPU_PRESET}, {"spl": 0.874, "success": 0.932,
              "softspl": 0.867})  # fmt: skip
    write_study(root)
    write_board(root)
    return root


def test_report_names_commands_machine_and_numbers_and_no_path(root, tmp_path, capsys):
    out = tmp_path / "docs" / "results.md"
    assert cli_main(["report", "--data-root", str(root), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    text = out.read_text()
    assert text.splitlines()[0] == GENERATED
    assert str(tmp_path) not in text  # no path of this machine
    assert "`benchmark run --task pointnav --curriculum swp10`" in text  # the main job: defaults left out
    assert "| 0.874 | 0.932 | 0.867 |" in text
    assert "`benchmark study tiny --curricula pointnav,wp2 --seeds 0,1 --preset smoke --budget 2048`" in text
    assert "`benchmark leaderboard --benchmark pointnav-quantico-v1`" in text
    assert cpu_model() in text and str(this_machine()) in text
    # the study's table: mean ± 95% t interval across the two seeds (0.5, 0.7 -> 0.600 ± 1.271)
    pointnav = next(line for line in text.splitlines() if line.startswith("| pointnav | final goal |"))
    assert "| 2 | 0.600 ± 1.271 |" in pointnav
    assert re.search(r"\| wp2 \| 2 A\* waypoints \| 2 \| 0\.850 ± 0\.635 \|", text)
    board = [line for line in text.splitlines() if "policy-a" in line or "| random |" in line]
    assert board[0].startswith("| 1 | policy-a |") and "0.800 ± 0.000" in board[0]
    # figures: the main job's (it is in no study) and the study's, copied beside the document
    figures = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert sorted(figures) == [
        "img/results/pointnav-swp10-quantico-0-cpu-s0-training_curve.png",
        "img/results/pointnav-swp10-quantico-0-cpu-s0-trajectories.png",
        "img/results/tiny-curves.png",
    ]
    assert all((out.parent / f).is_file() for f in figures)
    assert cli_main(["report", "--data-root", str(root), "--out", str(out)]) == 0  # its own file: replaced


def test_more_data_roots_add_their_sections_and_keep_every_figure(root, tmp_path, capsys):
    other = tmp_path / "other-root"
    shutil.copytree(root, other)  # the same run and study names under a second data root
    out = tmp_path / "both" / "results.md"
    argv = ["report", "--data-root", str(root), "--also", str(other), str(tmp_path / "nothing"), "--out", str(out)]
    assert cli_main(argv) == 2  # a data root that is not there is named, nothing written
    assert "--also data root not found" in capsys.readouterr().err and not out.exists()
    assert cli_main(argv[:5] + argv[6:]) == 0
    text = out.read_text()
    assert text.count("| 0.874 | 0.932 | 0.867 |") == 2
    figures = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert len(figures) == 6 and len(set(figures)) == 6 and all((out.parent / f).is_file() for f in figures)


def test_a_file_it_did_not_write_and_an_empty_root_are_refused(root, tmp_path, capsys):
    mine = tmp_path / "notes.md"
    mine.write_text("my notes\n")
    assert cli_main(["report", "--data-root", str(root), "--out", str(mine)]) == 2
    assert "was not written by `benchmark report`" in capsys.readouterr().err
    assert mine.read_text() == "my notes\n" and not (tmp_path / "img").exists()
    out = tmp_path / "empty.md"
    assert cli_main(["report", "--data-root", str(tmp_path / "nothing"), "--out", str(out)]) == 2
    assert "nothing to report" in capsys.readouterr().err and not out.exists()
    assert cli_main(["report", "--data-root", str(root), "--runs", "no-such-run", "--out", str(out)]) == 2
    assert "has no metrics.json" in capsys.readouterr().err and not out.exists()


def test_the_run_command_is_rebuilt_from_config_json():
    cfg = {"task": "pointnav_tl", "curriculum": "swp10", "scene": "pleasant-0", "seed": 1, "budget": 400_000,
           "preset": CPU_PRESET, "obs": "rendered", "init": "/somewhere/runs/src-run/checkpoints/model_9.pt",
           "nproc": 2}  # fmt: skip
    assert run_command(cfg) == (
        "benchmark run --task pointnav_tl --curriculum swp10 --seed 1 --budget 400000 --obs rendered "
        "--init src-run --nproc 2"
    )
    homes = {"task": "pointnav", "curriculum": "fwp", "scene": "gibson-quantico-0", "inputs": "paper",
             "scenes": [f"gibson-quantico-{k}" for k in range(4)], "benchmark": "pointnav-unseen-v1",
             "preset": {**CPU_PRESET, "lattice_spacing": 0.2}}  # fmt: skip
    assert run_command(homes) == (
        "benchmark run --task pointnav --curriculum fwp --scenes gibson-quantico:0-3 --inputs paper "
        "--benchmark pointnav-unseen-v1 --lattice-spacing 0.2"
    )
    assert run_command({**homes, "scenes": ["quantico-0", "pleasant-1"]}).count("--scenes quantico-0,pleasant-1") == 1
    for source in ("/elsewhere/runs/v2-run", "v2-run"):  # a path in a data root's config, a name in an archive's
        assert run_command({**homes, "trained_by": source}).endswith("--trained-by v2-run --lattice-spacing 0.2")
    scaled = {**homes, "preset": {**CPU_PRESET, "curriculum_scale": 0.12}}
    assert run_command(scaled).endswith("--benchmark pointnav-unseen-v1 --curriculum-scale 0.12")
    assert "--curriculum-scale" not in run_command({**scaled, "minutes": 60.0})  # --minutes chose it


def test_the_study_command_carries_every_setting_of_its_study_json():
    from benchmark.results_doc import study_command
    from benchmark.study.spec import StudySpec

    gen = StudySpec("gen", ("pointnav", "fwp"), (0, 1, 2), "cpu", 2_500_000, scene="gibson-quantico-0",
                    homes=(1, 4), benchmark="pointnav-unseen-v1", inputs="paper", lattice_spacing=0.2,
                    curriculum_scale=0.12)  # fmt: skip
    assert study_command(gen.to_dict()) == (
        "`benchmark study gen --curricula pointnav,fwp --seeds 0,1,2 --preset cpu --budget 2500000 "
        "--scene gibson-quantico-0 --inputs paper --homes 1,4 --benchmark pointnav-unseen-v1 --lattice-spacing 0.2 "
        "--curriculum-scale 0.12`"
    )


def test_a_run_is_reported_with_the_machine_it_ran_on_not_the_reports(tmp_path):
    root, out = tmp_path / "data", tmp_path / "docs" / "results.md"
    cfg = {"task": "pointnav", "curriculum": "fwp", "scene": "quantico-0", "seed": 3, "budget": 4096, "preset": "smoke"}
    gpu = Machine("Some Xeon", 16, "NVIDIA H100").to_dict()
    write_run(root, "elsewhere", cfg, {"spl": 0.5, "success": 0.6, "softspl": 0.5}, figures=False, machine=gpu)
    assert cli_main(["report", "--data-root", str(root), "--out", str(out)]) == 0
    text = out.read_text()
    assert "Machine: Some Xeon (16 cores), GPU NVIDIA H100\n" in text and "not recorded" not in text


def test_a_board_names_the_machines_of_the_runs_that_made_its_entries(tmp_path):
    root, out = tmp_path / "data", tmp_path / "docs" / "results.md"
    write_board(root)  # entries policy-a (a run of this root, below) and random (a baseline: no run folder)
    cfg = {"task": "pointnav", "curriculum": "fwp", "scene": "quantico-0", "seed": 0, "budget": 4096, "preset": "smoke"}
    gpu = Machine("Some Xeon", 16, "NVIDIA H100").to_dict()
    write_run(root, "policy-a", cfg, {"spl": 0.8, "success": 1.0, "softspl": 0.8}, figures=False, machine=gpu)
    assert cli_main(["report", "--data-root", str(root), "--out", str(out)]) == 0
    board = out.read_text().split("## Leaderboard", 1)[1].split("## ", 1)[0]
    assert "Machine: Some Xeon (16 cores), GPU NVIDIA H100 (1 of 2 entries with no run of this data root" in board
    assert str(this_machine()) not in board


def test_runs_with_and_without_a_recorded_machine_name_it_once_and_count_the_rest():
    here = Machine("Report CPU", 4)
    xeon = {"machine": Machine("Some Xeon", 16).to_dict()}
    assert (
        machines_line([xeon, xeon, {}], here)
        == "Some Xeon (16 cores), no GPU (1 of 3 runs made before runs recorded their machine)"
    )
    assert machines_line([xeon, xeon], here) == "Some Xeon (16 cores), no GPU"
    assert machines_line([{}], here).startswith("Report CPU (4 cores), no GPU (not recorded")


def test_the_machine_is_described_by_its_cpu_model(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: Intel(R) Xeon(R) CPU @ 2.00GHz\n\nprocessor\t: 1\n")
    assert cpu_model(info) == "Intel(R) Xeon(R) CPU @ 2.00GHz"
    assert cpu_model(tmp_path / "missing") != ""  # platform's answer
    assert str(Machine("AMD EPYC", 2)) == "AMD EPYC (2 cores), no GPU"
    assert str(Machine.from_dict({"cpu": "X", "cores": 16, "gpu": "NVIDIA H100"})) == "X (16 cores), GPU NVIDIA H100"


def assert_reports_a_real_study(root: Path, metrics: dict[str, dict], out: Path) -> None:
    """``benchmark report`` on a real study's data root (``tests/test_study.py``'s tiny study, after it finished):
    its table from results.csv, the leaderboard entries its runs submitted, their commands, no path."""
    assert cli_main(["report", "--data-root", str(root), "--out", str(out)]) == 0
    text = out.read_text()
    assert re.search(r"`benchmark study tiny --curricula pointnav,wp2 --seeds 0,1 --preset smoke --budget \d+`", text)
    for cur, tested in (("pointnav", "final goal"), ("wp2", "2 A\\* waypoints")):
        with (root / "studies" / "tiny" / "results.csv").open(newline="") as fh:
            est = t_interval([float(r["spl"]) for r in csv.DictReader(fh) if r["curriculum"] == cur])
        assert re.search(rf"\| {cur} \| {tested} \| 2 \| {est.mean:.3f} ± {est.half:.3f} \|", text), cur
    for name in metrics:
        assert f"| {name} |" in text  # its leaderboard entry
    assert "`benchmark leaderboard --benchmark pointnav-quantico-v1`" in text and cpu_model() in text
    assert str(root) not in text and "img/results/tiny-curves.png" in text
