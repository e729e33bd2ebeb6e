"""Training on many homes (``benchmark run --scenes``): the spec and its bad inputs (one line, exit 2, nothing
written), the interleaved env (each home steps as it would alone), the curriculum counted over all homes, the
memory check, and a smoke-size two-home run for real (SAPIEN rendering, a VAE on both homes' views, a latent
cache per home, training in both, a test in each)."""

from __future__ import annotations

import argparse
import json
import shutil
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from agents.perception import TwinEncoder, TwinVAE, make_config, read_vae_info, save_checkpoint
from agents.perception.latent_cache import open_cache
from agents.perception.lattice import LatticeSpec
from agents.policy import NavVecEnv
from agents.policy.cached_env import CachedPointNavEnv
from astarnav_core.errors import AstarNavError
from benchmark.cli import main as cli_main
from benchmark.home_cache_pool import build_home_caches, missing_caches
from benchmark.home_costs import HomeCost, HomesTooLarge, check_fits
from benchmark.presets import get_preset
from benchmark.run import run_config
from benchmark.run_config import RunConfig, load_run_config
from benchmark.run_homes import prepare_homes
from benchmark.run_inputs import home_cache_dir
from benchmark.run_vae import VAEHomesMismatch, homes_difference, prepare_shared_vae, shared_vae_path
from benchmark.scene_spec import parse_scenes, scenes_label
from curricula import make_curriculum
from curricula.homes import HomeCurricula
from scene_import import SceneBundle
from scene_import.families import SCENE_FAMILIES, register_scene_family
from tasks import make_episodes
from tasks.home_mix import HomeMixEnv, envs_per_home

SIZE = 32
RUN = "pointnav-swp10-quantico-1-2-smoke-s0"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def refused(argv: list[str], root, capsys) -> str:
    """Run ``benchmark run ARGV``: it must exit 2 with one line on stderr and leave no run folder."""
    assert cli_main(["run", *argv, "--data-root", str(root)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert not (root / "runs").exists() or not any((root / "runs").iterdir())
    return err


def test_a_scenes_spec_is_a_seed_range_or_a_list_and_names_its_run():
    assert parse_scenes("gibson-quantico:0-3") == tuple(f"gibson-quantico-{k}" for k in range(4))
    assert parse_scenes("quantico-1, pleasant-0") == ("quantico-1", "pleasant-0")
    assert scenes_label(parse_scenes("gibson-quantico:0-3")) == "gibson-quantico-0-3"
    assert scenes_label(("quantico-0",)) == "quantico-0"
    mixed = scenes_label(("quantico-0", "pleasant-2"))
    assert mixed.startswith("quantico-0-2homes-") and mixed != scenes_label(("quantico-0", "pleasant-3"))


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--scenes", "nowhere:0-1"], "unknown family 'nowhere'; families: quantico, pleasant, gibson-quantico"),
        (["--scenes", "quantico:3-1"], "the range ends (1) before it starts (3)"),
        (["--scenes", "quantico:1"], "a range is FAMILY:A-B"),
        (["--scenes", "quantico-0,quantico-0"], "quantico-0 given more than once"),
        (["--scenes", "quantico-0,no-such-home"], "home no-such-home is no scene of this data root"),
        (["--scene", "quantico-0", "--scenes", "quantico:0-1"], "--scene and --scenes both choose the homes"),
        (["--scenes", "quantico:0-1", "--obs", "rendered"], "reads each home's latent cache; drop --obs rendered"),
        (["--scenes", "quantico:0-1", "--nproc", "2", "--force"], "trains in one process; drop --nproc"),
        (["--preset", "smoke", "--scenes", "quantico:0-8"], "preset 'smoke' has 8; give at most 8 homes"),
    ],
)
def test_bad_scenes_are_refused_in_one_line_before_anything_is_written(argv, words, tmp_path, capsys):
    err = refused(argv, tmp_path / "data", capsys)
    assert words in err
    assert not (tmp_path / "data" / "scenes").exists()  # no home was built


def test_an_unbuildable_home_is_named_and_the_run_folder_discarded(tmp_path, capsys):
    @register_scene_family("broken-test")
    def broken(seed, name=None, data_root=None, overwrite=False):
        raise ValueError(f"no layout for seed {seed}")

    try:
        err = refused(["--preset", "smoke", "--scenes", "broken-test:4-5"], tmp_path / "data", capsys)
    finally:
        SCENE_FAMILIES.remove("broken-test")
    assert "home broken-test-4 cannot be built (ValueError: no layout for seed 4)" in err


def run_args(**kw) -> argparse.Namespace:
    base = dict.fromkeys(("resume", "seed", "minutes", "budget", "task", "curriculum", "env_id", "inputs", "scene"))
    base |= dict.fromkeys(("scenes", "name", "init", "obs", "lattice_spacing", "curriculum_scale", "preset"))
    return argparse.Namespace(**(base | kw))


def test_the_homes_and_the_lattice_spacing_are_settings_of_the_run(tmp_path):
    run_dir, cfg = run_config(run_args(preset="smoke", scenes="gibson-quantico:2-3", lattice_spacing=0.5), tmp_path)
    assert run_dir.name == "pointnav-swp10-gibson-quantico-2-3-smoke-s0" and cfg.multi_home
    assert cfg.scenes == ("gibson-quantico-2", "gibson-quantico-3") and cfg.preset.lattice_spacing == 0.5
    cfg.save(run_dir / "config.json")
    assert load_run_config(run_dir / "config.json") == cfg
    with pytest.raises(AstarNavError, match="--lattice-spacing 1.0 contradicts the run's 0.5"):
        run_config(run_args(resume=cfg.name, lattice_spacing=1.0), tmp_path)
    with pytest.raises(AstarNavError, match="--curriculum-scale 0.1 contradicts the run's 0.0001"):
        run_config(run_args(resume=cfg.name, curriculum_scale=0.1), tmp_path)
    with pytest.raises(AstarNavError, match="--rebuild trains again the VAE whose latents the run's policy reads"):
        run_config(run_args(resume=cfg.name, rebuild=True), tmp_path)
    _, resumed = run_config(run_args(resume=cfg.name, scenes="gibson-quantico:2-3"), tmp_path)
    assert resumed == cfg
    one = RunConfig.from_dict(cfg.to_dict() | {"config_version": 2, "scenes": None, "homes": None})
    assert one.scenes == ("gibson-quantico-2",) and not one.multi_home  # a version-2 run trained in its scene


def test_a_vaes_homes_differ_from_the_runs_by_name_hash_or_order():
    home = lambda name, sha: SimpleNamespace(name=name, sha256=sha)  # noqa: E731
    recorded = [{"scene": "a-0", "sha256": "1" * 64}, {"scene": "a-1", "sha256": "2" * 64}]
    assert homes_difference(recorded, [home("a-0", "1" * 64), home("a-1", "2" * 64)]) == ""
    assert homes_difference(recorded, [home("a-0", "1" * 64), home("a-1", "3" * 64)]) == (
        "a-1 changed since (sha256 222222222222, now 333333333333)"
    )
    diff = homes_difference(recorded, [home("a-0", "1" * 64), home("a-2", "2" * 64)])
    assert diff == "a-2 is not among them; it has a-1, the run does not"
    assert "another order" in homes_difference(recorded, [home("a-1", "2" * 64), home("a-0", "1" * 64)])


def test_homes_that_do_not_fit_in_memory_are_refused_with_the_figure():
    costs = [HomeCost(f"h-{k}", 1000, 600 * 2**20, 400 * 2**20, False) for k in range(4)]
    check_fits(costs, 8 * 2**30)  # 4 GiB of 6.4 usable
    with pytest.raises(HomesTooLarge, match=r"4 homes need 3.91 GiB \(~1,000 MiB a home.*give at most 2 homes, or"):
        check_fits(costs, 3 * 2**30)


def test_a_run_whose_homes_exceed_the_memory_is_refused_before_its_folder_is_written(tmp_path, capsys, monkeypatch):
    import benchmark.run_homes as run_homes

    monkeypatch.setattr(run_homes, "available_memory", lambda: 600 * 2**20)  # the homes are built, then weighed
    err = refused(["--preset", "smoke", "--scenes", "quantico:1-2"], tmp_path / "data", capsys)
    assert "--scenes: 2 homes need 1.05 GiB (~537 MiB a home: latent cache and goal fields)" in err
    assert "this machine has 600 MiB available (80% usable): not one home fits: give a coarser" in err
    assert not (tmp_path / "data" / "vaes").exists()  # refused before any VAE or cache work


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    """quantico-0 with a random 32 px VAE's latent cache on a 1 m lattice."""
    from scene_import import build_procedural

    root = tmp_path_factory.mktemp("mix_home")
    bundle = build_procedural("quantico", 0, data_root=root)
    torch.manual_seed(0)
    vae = bundle.path / "vae" / "test.safetensors"
    save_checkpoint(vae, TwinVAE(make_config("cpu", width=SIZE)))
    encoder = TwinEncoder.load(vae, use_mu=True)
    return bundle, encoder, open_cache(bundle, vae, encoder, LatticeSpec(spacing=1.0), progress=False)


def two_homes(home, counts, curricula=(None, None)):
    """Two cached envs on the one bundle with different episodes: home ``h`` holds ``counts[h]`` envs."""
    bundle, _, cache = home
    return [
        CachedPointNavEnv(bundle, make_episodes(bundle, "val", 4, seed=h), cache, n, goal_provider=cur, seed=0)
        for h, (n, cur) in enumerate(zip(counts, curricula, strict=True))
    ]


def test_home_mix_steps_each_home_as_it_steps_alone(home):
    counts = envs_per_home(5, 2)
    assert counts == [3, 2]
    mix, alone = HomeMixEnv(two_homes(home, counts)), two_homes(home, counts)
    slots = [[0, 2, 4], [1, 3]]  # env i plays in home i mod 2
    mix.max_episode_steps = 15
    for env in alone:
        env.max_episode_steps = 15
    (obs, info), parts = mix.reset(seed=3), [env.reset(seed=3) for env in alone]
    assert torch.equal(info["home"], torch.tensor([0, 1, 0, 1, 0]))
    rng, ended = np.random.default_rng(0), 0
    for _ in range(40):
        for h, (o, _) in enumerate(parts):
            assert torch.equal(obs["posterior"][slots[h]], o["posterior"])
            assert torch.equal(obs["pointgoal"][slots[h]], o["pointgoal"])
        actions = torch.as_tensor(rng.choice(3, size=5, p=[0.6, 0.2, 0.2]))
        obs, reward, term, trunc, info = mix.step(actions)
        steps = [env.step(actions[s]) for env, s in zip(alone, slots, strict=True)]
        parts = [(o, i) for o, _, _, _, i in steps]
        for h, (_, r, t, u, i) in enumerate(steps):
            s = slots[h]
            assert torch.equal(reward[s], r) and torch.equal(term[s], t) and torch.equal(trunc[s], u)
            assert torch.equal(info["positions"][s], i["positions"])
            if "episode" in i:
                assert torch.equal(info["episode"]["spl"][s][i["done_mask"]], i["episode"]["spl"][i["done_mask"]])
        ended += int(info["done_mask"].sum())
    assert ended >= 5  # every env ended an episode at least once (15-step limit)


def test_the_curriculum_counts_the_episodes_of_every_home(home):
    bundle, encoder, _ = home
    curricula = [make_curriculum("swp10", bundle.navmap, scale=0.0001) for _ in range(2)]
    shared = HomeCurricula(curricula)
    env = HomeMixEnv(two_homes(home, [2, 2], curricula))
    env.max_episode_steps = 10
    vec = NavVecEnv(env, encoder, shared, 10, seed=0)
    rng = np.random.default_rng(1)
    for _ in range(25):
        vec.step(torch.as_tensor(rng.choice(3, size=(4, 1)), dtype=torch.float32))
    assert vec.total_episodes >= 8 and sum(vec.home_episodes) == vec.total_episodes
    assert all(n >= 4 for n in vec.home_episodes)  # both homes trained
    assert [c.episodes for c in curricula] == [vec.total_episodes] * 2  # one schedule over all homes
    assert shared.stage_info()["stage"] == curricula[1].stage() > 0
    assert shared.final_stage() == curricula[0].final_stage() == 6  # what the end-of-training check reads
    state = vec.training_state()
    assert state["home_episodes"] == vec.home_episodes and state["curriculum"]["homes"] == 2
    fresh = [make_curriculum("swp10", bundle.navmap, scale=0.0001) for _ in range(2)]
    HomeCurricula(fresh).load_state_dict(state["curriculum"])
    assert [c.episodes for c in fresh] == [vec.total_episodes] * 2


@pytest.fixture(scope="module")
def two_home_run(tmp_path_factory):
    """``benchmark run --preset smoke --scenes quantico:1-2``, for real (homes without a benchmark: no baselines to
    evaluate; a budget of 1024 steps an env, so that every env ends episodes at the 500-step limit)."""
    root = tmp_path_factory.mktemp("multi_home") / "data"
    argv = ["run", "--preset", "smoke", "--scenes", "quantico:1-2", "--budget", "8192", "--data-root", str(root)]
    assert cli_main(argv) == 0
    return root, root / "runs" / RUN


@pytest.mark.slow
def test_a_two_home_smoke_run_trains_in_both_homes_and_tests_in_each(two_home_run):
    root, run_dir = two_home_run
    cfg = json.loads((run_dir / "config.json").read_text())
    assert cfg["scenes"] == ["quantico-1", "quantico-2"] and cfg["scene"] == "quantico-1"
    assert [h["scene"] for h in cfg["homes"]] == cfg["scenes"]
    bundles = [SceneBundle.load(name, root) for name in cfg["scenes"]]
    assert cfg["vae"] == str(shared_vae_path(root, get_preset("smoke"), tuple(cfg["scenes"])))
    recorded = read_vae_info(cfg["vae"])["homes"]
    assert recorded == [{"scene": b.name, "sha256": b.sha256} for b in bundles]
    for b in bundles:  # a latent cache per home, encoded with the shared VAE
        assert (root / "vaes" / "smoke-quantico-1-2.latents" / b.name / "latents.npy").is_file()
    assert json.loads((run_dir / "manifest.json").read_text())["extra"]["scenes"] == cfg["scenes"]
    metrics = json.loads((run_dir / "metrics.json").read_text())
    per_home = metrics["train"]["episodes_per_home"]
    assert list(per_home) == cfg["scenes"] and min(per_home.values()) >= 4  # each of its envs ended episodes
    assert sum(per_home.values()) == metrics["train"]["episodes"] == metrics["train"]["curriculum"]["episodes"]
    tests = metrics["test_homes"]
    assert list(tests) == cfg["scenes"] and all(t["episodes"] == 2 for t in tests.values())
    assert metrics["test"]["episodes"] == 4
    assert metrics["test"]["spl"] == pytest.approx(np.mean([t["spl"] for t in tests.values()]))
    assert {e["home"] for e in metrics["test_episodes"]} == set(cfg["scenes"])


@pytest.mark.slow
def test_a_two_home_run_keeps_its_homes_and_refuses_a_vae_of_other_homes(two_home_run, capsys):
    root, run_dir = two_home_run
    argv = ["run", "--resume", RUN, "--scenes", "quantico:1-3", "--data-root", str(root)]
    assert cli_main(argv) == 2
    assert "--scenes ['quantico-1', 'quantico-2', 'quantico-3'] contradicts the run's scenes" in capsys.readouterr().err
    cfg = json.loads((run_dir / "config.json").read_text())
    swapped = [SceneBundle.load(name, root) for name in reversed(cfg["scenes"])]
    preset = get_preset("smoke")
    other = shared_vae_path(root, preset, tuple(b.name for b in swapped))
    shutil.copy(cfg["vae"], other)  # a VAE on the same homes in another order is another VAE
    with pytest.raises(VAEHomesMismatch, match="its homes are in another order .*pass --rebuild"):
        prepare_shared_vae(swapped, root, preset)


@pytest.mark.slow
def test_a_study_builds_the_home_caches_side_by_side_as_a_run_builds_them_one_by_one(two_home_run):
    root, run_dir = two_home_run
    cfg, inputs = prepare_homes(load_run_config(run_dir / "config.json"), root)
    folders = [home_cache_dir(inputs, h) for h in inputs.homes]
    one_by_one = [np.load(f / "latents.npy") for f in folders]  # built by the run itself
    assert not missing_caches(inputs) and build_home_caches(cfg, inputs, root, jobs=2) == 0  # nothing to build
    for f in folders:
        shutil.rmtree(f)
    assert [h.bundle.name for h in missing_caches(inputs)] == ["quantico-1", "quantico-2"]
    assert build_home_caches(cfg, inputs, root, jobs=2) == 2
    assert not missing_caches(inputs)
    for f, table in zip(folders, one_by_one, strict=True):  # float16 posteriors; threads may reorder sums
        np.testing.assert_allclose(np.load(f / "latents.npy").astype(np.float32), table, rtol=1e-2, atol=2e-3)


def test_curriculum_scale_replaces_the_presets_and_is_refused_beside_minutes(tmp_path):
    _, cfg = run_config(run_args(scenes="gibson-quantico:2-3", curriculum_scale=0.12), tmp_path)
    assert cfg.preset.curriculum_scale == 0.12 and cfg.preset.lattice_spacing == 0.1  # the rest is the preset's
    with pytest.raises(AstarNavError, match="--minutes scales the curriculum"):
        run_config(run_args(curriculum_scale=0.12, minutes=50.0), tmp_path)
