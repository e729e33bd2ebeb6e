"""Projections from the machine at hand: a real calibration chooses the cache or rendering by cost, ``--minutes``
buys a budget that fits, and a real smoke run's projection lands within 25 % of its measured wall time; a run
resumed after its training finished reports the iterations a fresh one does, and projects no training; the same
command run again reports the finished run."""

from __future__ import annotations

import json
import time

import pytest

from benchmark.cli import main as cli_main
from benchmark.presets import get_preset
from benchmark.projection import Work, budget_for, choose, project, scaled_preset
from benchmark.schedule import BudgetTooSmall

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def cpu_calibration(tmp_path_factory):
    """The cpu preset calibrated on quantico-0 (its real 0.1 m lattice is the work to project)."""
    from agents.perception.lattice import Lattice, LatticeSpec
    from benchmark.calibrate import calibrate
    from benchmark.run_inputs import prepare_episodes, prepare_scene

    root = tmp_path_factory.mktemp("calibration")
    bundle = prepare_scene("quantico-0", root)
    preset = get_preset("cpu")
    train = prepare_episodes(bundle, "train", 64, seed=0)
    cal = calibrate(preset, bundle, train, "swp10", "PointNav-v1", root)
    poses = Lattice(bundle.navmap, LatticeSpec(preset.lattice_spacing)).num_poses
    work = Work(vae_views=0, vae_iterations=0, cache_poses=poses, eval_steps=preset.test_episodes * 72)
    return cal, preset, work


@pytest.mark.slow
def test_the_cheaper_observations_are_chosen_by_projected_cost(cpu_calibration):
    """``--budget 4000`` renders rather than first building the whole latent cache; the main job's budget
    builds the cache once and trains on it."""
    cal, preset, work = cpu_calibration
    assert work.cache_poses > 200_000
    small = choose(cal, preset, work, 0.0, budget=4000)
    assert small.obs == "rendered" and small.seconds["latent cache"] == 0
    assert small.total_s < project(cal, preset, "cached", 4000, work, 0.0).total_s
    assert choose(cal, preset, work, 0.0, budget=preset.budget).obs == "cached"
    built = Work(0, 0, 0, work.eval_steps)  # a cache on disk costs nothing to use
    assert choose(cal, preset, built, 0.0, budget=4000).obs == "cached"


@pytest.mark.slow
def test_minutes_buy_the_budget_that_fits_them(cpu_calibration):
    cal, preset, work = cpu_calibration
    floor = project(cal, preset, "rendered", 0, work, 0.0).total_s / 60
    minutes = floor + 5
    chosen = choose(cal, preset, work, 0.0, minutes=minutes)
    per_it = (preset.num_envs if chosen.obs == "cached" else preset.rendered_envs) * preset.num_steps_per_env
    assert chosen.budget >= per_it and chosen.budget % per_it == 0
    assert chosen.total_s <= minutes * 60
    over = project(cal, preset, chosen.obs, chosen.budget + per_it, work, 0.0)
    assert over.total_s > minutes * 60 * 0.99  # one more iteration would (about) not fit
    assert budget_for(cal, preset, chosen.obs, minutes, work, 0.0) == chosen.budget
    scaled = scaled_preset(preset, chosen.budget)
    assert scaled.curriculum_scale == pytest.approx(preset.curriculum_scale * chosen.budget / preset.budget)
    with pytest.raises(BudgetTooSmall, match="alone are projected at"):
        choose(cal, preset, work, 0.0, minutes=floor * 0.5)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """A smoke run on a scene no benchmark uses (evaluated in process), timed around the command."""
    root = tmp_path_factory.mktemp("projected")
    argv = ["run", "--preset", "smoke", "--scene", "quantico-1", "--name", "p1", "--data-root", str(root)]
    t = time.perf_counter()
    assert cli_main(argv) == 0
    wall = time.perf_counter() - t
    return root, wall, json.loads((root / "runs" / "p1" / "metrics.json").read_text())


@pytest.mark.slow
def test_a_smoke_runs_projection_is_within_a_quarter_of_its_wall_time(smoke_run, capsys):
    """A calibration check, not a speed bound: the projection made at start against the same run's wall time."""
    _, wall, metrics = smoke_run
    projected = metrics["projection"]["total_s"]
    assert set(metrics["projection"]["seconds"]) == {"VAE", "latent cache", "training", "evaluation"}
    assert abs(projected - wall) / wall <= 0.25, (projected, wall, metrics["projection"], metrics["seconds"])


@pytest.mark.slow
def test_a_run_resumed_after_training_reports_the_iterations_of_a_fresh_one(smoke_run, capsys):
    root, _, fresh = smoke_run
    assert fresh["train"]["iterations"] == 8  # 2048 steps of 8 envs x 32 steps
    metrics = root / "runs" / "p1" / "metrics.json"
    before = metrics.read_bytes()
    argv = ["run", "--preset", "smoke", "--scene", "quantico-1", "--name", "p1", "--data-root", str(root)]
    assert cli_main(argv) == 0  # the same command again: the finished run's result, nothing run or rewritten
    out = capsys.readouterr()
    assert "exists with these settings: continuing it" in out.out and "p1 is finished" in out.out, out
    assert f"test SPL {fresh['test']['spl']:.3f}" in out.out and metrics.read_bytes() == before
    assert cli_main([*argv, "--seed", "1"]) != 0  # other settings: the name is taken
    assert "exists: pass --resume p1 to continue it, or --name NEW" in capsys.readouterr().err
    metrics.unlink()  # killed after training, before its test: resumed, it is tested again
    assert cli_main(["run", "--resume", "p1", "--data-root", str(root)]) == 0
    resumed = json.loads((root / "runs" / "p1" / "metrics.json").read_text())
    assert resumed["train"]["iterations"] == fresh["train"]["iterations"]
    assert resumed["train"]["steps"] == fresh["train"]["steps"]
    assert fresh["projection"]["seconds"]["training"] > 0
    assert resumed["projection"]["seconds"]["training"] == 0  # its checkpoint holds the whole budget
