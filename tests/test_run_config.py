"""The typed run config: the main job resolves to the values it always had, old config.json files are migrated,
bad settings (seeds among them) are refused before anything is written, presets are frozen all the way down."""

from __future__ import annotations

import argparse
import dataclasses
import json

import pytest

from agents.policy.inputs import UnknownInputProfile
from astarnav_core.atomic import write_json
from astarnav_core.errors import AstarNavError
from benchmark.cli import main as cli_main
from benchmark.presets import EPISODE_STEPS, EXPERIMENT_PRESETS, get_preset
from benchmark.run import resolve_init, run_config
from benchmark.run_config import CONFIG_VERSION, RunConfig, RunConfigError, load_run_config, migrate_v1
from benchmark.run_train import rl_train_cfg
from benchmark.rundir import run_path, run_seconds
from tasks.lifecycle import MAX_EPISODE_STEPS

# `benchmark run --task pointnav --curriculum swp10` as the dict-config code resolved it (its config.json before
# preparation), computed once from that code and written out here
OLD_MAIN_JOB = {
    "name": "pointnav-swp10-quantico-0-cpu-s0",
    "task": "pointnav",
    "curriculum": "swp10",
    "scene": "quantico-0",
    "seed": 0,
    "env_id": "PointNav-v1",
    "budget": 2500000,
    "preset": {
        "sensor": 64,
        "vae_preset": "cpu",
        "vae_overrides": {},
        "vae_name": "cpu",
        "obs": "cached",
        "lattice_spacing": 0.1,
        "train_episodes": 2000,
        "test_episodes": 500,
        "num_envs": 64,
        "rendered_envs": 32,
        "eval_envs": 8,
        "num_steps_per_env": 64,
        "budget": 2500000,
        "save_interval": 20,
        "curriculum_scale": 0.25,
        "steps_per_episode": 72,
        "expected_sps": {"cached": 1700, "rendered": 250},
        "ppo": {
            "num_mini_batches": 2,
            "num_learning_epochs": 4,
            "schedule": "fixed",
            "learning_rate": 0.0003,
            "entropy_coef": 0.03,
        },
        "policy_use_mu": True,
        "torch_threads": 1,
        "expected_minutes": {"vae": 2.7, "cache": 14.4, "eval": 6.9},
        "name": "cpu",
    },
    "obs": "cached",
    "init": None,
    "nproc": 1,
}
# what that code handed rsl-rl's runner for it (besides the actor and critic networks, agents.policy's own)
OLD_MAIN_JOB_RSL_RL = {
    "num_steps_per_env": 64,
    "save_interval": 20,
    "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
    "algorithm": {
        "class_name": "agents.policy.shared:SharedTrunkPPO",
        "gamma": 0.95,
        "clip_param": 0.1,
        "lam": 1.0,
        "optimizer": "adam",
        "num_mini_batches": 2,
        "num_learning_epochs": 4,
        "schedule": "fixed",
        "learning_rate": 0.0003,
        "entropy_coef": 0.03,
    },
    "logger": "tensorboard",
    "check_for_nan": False,
    "run_name": "pointnav-swp10-quantico-0-cpu-s0",
}
PREPARED = {"vae": "/data/scenes/quantico-0/vae/cpu.safetensors", "scene_sha256": "ab" * 32}


def run_args(**kw) -> argparse.Namespace:
    base = {
        "task": None,
        "curriculum": None,
        "preset": None,
        "budget": None,
        "seed": None,
        "scene": None,
        "name": None,
        "init": None,
        "resume": None,
        "env_id": None,
        "obs": None,
    }
    return argparse.Namespace(**{**base, **kw})


def test_the_main_job_resolves_to_the_values_the_dict_config_had(tmp_path):
    run_dir, cfg = run_config(run_args(task="pointnav", curriculum="swp10"), tmp_path)
    assert run_dir == tmp_path / "runs" / "pointnav-swp10-quantico-0-cpu-s0"
    new = cfg.to_dict()
    dropped = ("expected_sps", "expected_minutes")  # speeds of one machine: calibrated at start now
    old = {**OLD_MAIN_JOB, "preset": {k: v for k, v in OLD_MAIN_JOB["preset"].items() if k not in dropped}}
    added = {"config_version": 4, "inputs": "default", "minutes": None, "scenes": ["quantico-0"], "homes": None}
    added |= {"benchmark": "", "trained_by": None}  # tested where its home counts; its own training
    added |= {"vae": None, "scene_sha256": None, "train_episodes": None, "test_episodes": None}  # until prepared
    preset_added = {"test_steps_per_episode": 72, "train_episode_steps": 500}
    assert new == {**old, **added, "preset": {**old["preset"], **preset_added}}
    rl = rl_train_cfg(cfg, num_actions=3)
    assert {k: v for k, v in rl.items() if k not in ("actor", "critic")} == OLD_MAIN_JOB_RSL_RL


def test_an_old_config_json_is_migrated_and_resumes(tmp_path):
    """A config.json as the dict-config code wrote it (no config_version), and one from before env ids, the
    latent cache and --nproc (no obs, env_id, nproc; a preset without policy_use_mu / torch_threads)."""
    run_dir = tmp_path / "runs" / "pointnav-swp10-quantico-0-cpu-s0"
    write_json(run_dir / "config.json", OLD_MAIN_JOB | PREPARED)
    cfg = load_run_config(run_dir / "config.json")
    assert cfg.config_version == CONFIG_VERSION and cfg.inputs == "default" and cfg.vae == PREPARED["vae"]
    assert cfg.preset == get_preset("cpu")  # the same preset, as the dataclass
    same, resumed = run_config(run_args(resume=cfg.name, budget=4096), tmp_path)
    assert same == run_dir and resumed.budget == 4096 and resumed.obs == "cached"
    assert json.loads((run_dir / "config.json").read_text()) == OLD_MAIN_JOB | PREPARED  # read, not rewritten

    older = {k: v for k, v in OLD_MAIN_JOB.items() if k not in ("obs", "env_id", "nproc")}
    older["preset"] = {k: v for k, v in OLD_MAIN_JOB["preset"].items() if k not in ("policy_use_mu", "torch_threads")}
    migrated = migrate_v1(older)
    assert (migrated["obs"], migrated["env_id"], migrated["nproc"]) == ("rendered", "PointNav-v1", 1)
    cfg = RunConfig.from_dict(older)
    assert cfg.preset.policy_use_mu is None and cfg.preset.torch_threads is None  # the VAE's own, torch's own
    assert cfg.preset.test_steps_per_episode == cfg.preset.steps_per_episode
    assert cfg.preset.train_episode_steps == MAX_EPISODE_STEPS  # what every run before version 4 trained with


def test_the_presets_episode_limit_is_the_tasks():
    assert EPISODE_STEPS == MAX_EPISODE_STEPS
    assert get_preset("cpu").train_episode_steps == get_preset("paper").train_episode_steps == MAX_EPISODE_STEPS
    assert get_preset("smoke").train_episode_steps < get_preset("smoke").budget // get_preset("smoke").num_envs


def test_malformed_and_future_configs_are_refused_naming_what_is_wrong(tmp_path):
    broken = {**OLD_MAIN_JOB, "preset": {"name": "cpu", "sensor": 64}}
    with pytest.raises(AstarNavError, match=r"preset 'cpu' in config.json: missing \['budget'"):
        RunConfig.from_dict(broken)
    with pytest.raises(RunConfigError, match="config_version 7 is not one this version reads"):
        RunConfig.from_dict({**OLD_MAIN_JOB, "config_version": 7})
    with pytest.raises(UnknownInputProfile, match="unknown --inputs 'bogus'; known: default, paper"):
        RunConfig.from_dict(migrate_v1(OLD_MAIN_JOB) | {"inputs": "bogus"})
    path = tmp_path / "config.json"
    path.write_text("{not json")
    with pytest.raises(RunConfigError, match="cannot be read"):
        load_run_config(path)


def test_the_inputs_setting_is_recorded(tmp_path):
    _, cfg = run_config(run_args(preset="smoke", name="r1"), tmp_path)
    paper = cfg.with_changes(inputs="paper")
    paper.save(tmp_path / "config.json")
    assert json.loads((tmp_path / "config.json").read_text())["inputs"] == "paper"
    assert load_run_config(tmp_path / "config.json") == paper


@pytest.mark.parametrize("seed", ["-1", "99999999999999999999", "4294967296"])
def test_a_seed_numpy_and_torch_cannot_take_is_refused_before_anything_is_written(tmp_path, capsys, seed):
    root = tmp_path / "data"
    assert cli_main(["run", "--seed", seed, "--preset", "smoke", "--data-root", str(root)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: --seed {seed}: a seed is a whole number from 0 to 4294967295\n"  # one line
    assert not root.exists()  # nothing prepared, recorded or trained
    assert run_config(run_args(seed=2**32 - 1, preset="smoke", name="r1"), root)[1].seed == 2**32 - 1


def test_minutes_and_budget_are_one_choice(tmp_path, capsys):
    root = tmp_path / "data"
    assert cli_main(["run", "--minutes", "5", "--budget", "100", "--preset", "smoke", "--data-root", str(root)]) == 2
    assert "--minutes and --budget both choose the budget" in capsys.readouterr().err
    _, cfg = run_config(run_args(preset="smoke", name="r1"), root)
    cfg.save(run_path(root, "r1") / "config.json")
    with pytest.raises(AstarNavError, match="--minutes chooses a new run's budget"):
        run_config(run_args(resume="r1", minutes=5.0), root)
    assert not (root / "runs" / "r1" / "checkpoints").exists()


def test_the_run_folder_has_one_path_and_one_name_check(tmp_path):
    assert run_path(tmp_path, "r1") == tmp_path / "runs" / "r1"
    for bad in ("../escape", "", "a/b", ".hidden"):
        with pytest.raises(AstarNavError, match="invalid run name"):
            run_path(tmp_path, bad)
    with pytest.raises(AstarNavError, match="neither a checkpoint file nor a run"):
        resolve_init("../../etc", tmp_path)


def test_a_resumed_runs_wall_time_counts_the_training_of_every_session(tmp_path):
    metrics = {"seconds": {"prepare": 20.0, "train": 2.0, "eval": 400.0, "total": 422.0}}  # the last session's
    assert run_seconds(tmp_path, metrics) == 422.0  # no manifest: the last session is all there is to count
    (tmp_path / "manifest.json").write_text(json.dumps({"wall_time_s": 22.0}))  # no earlier session
    assert run_seconds(tmp_path, metrics) == 422.0
    (tmp_path / "manifest.json").write_text(json.dumps({"wall_time_s": 1622.0}))  # 1600 s in earlier sessions
    assert run_seconds(tmp_path, metrics) == 422.0 + 1600.0
    metrics["train"] = {"trained_by": "twin"}  # as run_reuse.reuse_note writes it
    assert run_seconds(tmp_path, metrics) == 422.0  # a reused run's training is its twin's, not counted again


def test_presets_are_frozen_all_the_way_down():
    from agents.perception import VAE_PRESETS
    from agents.policy import PAPER_PPO

    for preset in EXPERIMENT_PRESETS.values():
        for value in (preset, preset.ppo, preset.vae_overrides, VAE_PRESETS[preset.vae_preset], PAPER_PPO):
            assert dataclasses.is_dataclass(value)
            with pytest.raises(dataclasses.FrozenInstanceError):
                setattr(value, dataclasses.fields(value)[0].name, None)
        assert not any(isinstance(getattr(preset, f.name), dict | list) for f in dataclasses.fields(preset))
        assert type(preset).from_dict(preset.to_dict()) == preset  # config.json round trip


def test_a_study_reuses_a_run_whose_config_json_is_version_1(tmp_path):
    from benchmark.study.runner import classify
    from benchmark.study.spec import resolve_spec

    spec = resolve_spec("s", tmp_path, "swp10", "1", "cpu")
    cell = spec.cells()[0]
    run_dir = run_path(tmp_path, spec.run_name(cell))
    write_json(run_dir / "config.json", OLD_MAIN_JOB | PREPARED)
    (run_dir / "metrics.json").write_text("{}")
    assert classify(spec, tmp_path, cell).status == "done"
