"""Training tests on real rendering: PPO-LSTM beats the random agent on short PointNav episodes (slow), and a
resumed run continues the iteration count and the curriculum stage.

The learning test reads 256 VAE latents plus (rho, cos phi, sin phi, heading); with the raw (rho, phi) it stayed
at greedy 0.00 vs random 0.06 after 20k steps, with cos/sin it reaches ~0.8.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import torch

from agents.baselines import RandomAgent
from agents.evaluate import evaluate
from agents.policy import NavRunner, NavVecEnv, PolicyAgent, latest_checkpoint, read_policy_checkpoint, train_cfg
from benchmark.presets import get_preset

SENSOR = 32


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    from scene_import import build_procedural
    from scene_import.render_device import require_render_device
    from tasks import make_episodes

    require_render_device()
    root = tmp_path_factory.mktemp("training_home")
    bundle = build_procedural("quantico", 0, data_root=root)
    pool = make_episodes(bundle, "train", 400, seed=0)
    short = [e for e in pool if 1.0 <= e.geodesic_distance <= 4.0]
    assert len(short) >= 40, f"only {len(short)} short episodes in the pool"
    return root, bundle, short[:-16], short[-16:]


def encoder(seed: int = 0):
    """A randomly initialised twin VAE encoder giving mu (deterministic features of the real frames)."""
    from agents.perception import TwinEncoder, TwinVAE, make_config

    torch.manual_seed(seed)
    return TwinEncoder(TwinVAE(make_config("cpu", use_mu=True)), seed=seed)


def make_vec(home, curriculum, episodes, num_envs: int, seed: int = 0) -> NavVecEnv:
    from tasks import bundle_env

    root, bundle, _, _ = home
    env = bundle_env(bundle, root, episodes, SENSOR, num_envs=num_envs, goal_provider=curriculum, seed=seed)
    return NavVecEnv(env, encoder(seed), curriculum, env.max_episode_steps, seed=seed)


def quiet(fn, *args):
    with contextlib.redirect_stdout(io.StringIO()):
        return fn(*args)


def test_resume_continues_iterations_and_curriculum_stage(home, tmp_path):
    from curricula import make_curriculum

    _, bundle, train, _ = home
    curriculum = make_curriculum("swp10", bundle.navmap, scale=0.001)  # stage 1 from episode 10
    vec = make_vec(home, curriculum, train, num_envs=2)
    cfg = train_cfg(vec.num_categories, num_steps_per_env=8, save_interval=1, ppo=get_preset("smoke").ppo.for_rsl_rl())
    runner = quiet(NavRunner, vec, cfg, tmp_path)
    quiet(runner.learn, 2)
    for _ in range(15):  # as if 15 training episodes had finished: SWP-10 is now in stage 1 (WP-8)
        curriculum.episode_done(False)
    runner.save(str(tmp_path / "model_1.pt"))
    stage = curriculum.stage_info()
    assert stage["stage"] == 1 and stage["n_waypoints"] == 8
    vec.close()

    fresh = make_curriculum("swp10", bundle.navmap, scale=0.001)
    vec2 = make_vec(home, fresh, train, num_envs=2)
    resumed = quiet(NavRunner, vec2, cfg, tmp_path)
    resumed.load(latest_checkpoint(tmp_path / "checkpoints"))
    assert resumed.current_learning_iteration == 2
    assert fresh.stage_info() == stage and vec2.total_steps == vec.total_steps
    # the run's wall clock goes on from the checkpoint's (what the leaderboard shows as its wall time)
    saved = read_policy_checkpoint(latest_checkpoint(tmp_path / "checkpoints"))["infos"]["train_state"]
    assert saved["wall_seconds"] > 0 and vec2.seconds_before == saved["wall_seconds"]
    assert vec2.wall_seconds() > saved["wall_seconds"]
    quiet(resumed.learn, 1)
    assert latest_checkpoint(tmp_path / "checkpoints").name == "model_2.pt"
    assert fresh.stage_info()["stage"] >= 1  # the schedule never restarts from stage 0
    vec2.close()


def greedy_success(home, agent, episodes, seed: int = 0) -> float:
    from tasks import bundle_env

    root, bundle, _, _ = home
    env = bundle_env(bundle, root, episodes, SENSOR, split="test", num_envs=4, seed=seed, shuffle=False)
    env.max_episode_steps = 100
    result = evaluate(env, agent, len(episodes), seed=seed, progress=False)
    env.close()
    return result.summary()["success"]


@pytest.mark.slow
def test_ppo_lstm_beats_random_on_short_episodes(home):
    from curricula import make_curriculum

    _, bundle, train, test = home
    preset = get_preset("smoke")
    curriculum = make_curriculum("pointnav", bundle.navmap)
    vec = make_vec(home, curriculum, train, num_envs=preset.rendered_envs)
    vec.env.max_episode_steps = vec.max_episode_length = 100  # short episodes: 1-4 m geodesic
    cfg = train_cfg(vec.num_categories, preset.num_steps_per_env, save_interval=10**6, ppo=preset.ppo.for_rsl_rl())
    runner = quiet(NavRunner, vec, cfg, None)
    quiet(runner.learn, 160)
    vec.close()
    train_success = float(np.mean([h["success"] for h in vec.history[-40:]]))
    policy = PolicyAgent(runner.alg.get_policy(), vec.encoder)
    trained = greedy_success(home, policy, test)
    random = greedy_success(home, RandomAgent(vec.num_categories, seed=0), test)
    print(f"train success (last 40 episodes) {train_success:.2f}, greedy test {trained:.2f}, random {random:.2f}")
    assert trained >= random + 0.3, (trained, random)


def test_perf_rows_measure_the_cpu_preset_shape():
    """``benchmark perf``'s training rows use the cpu preset's PPO shape and rendered batch (agents cannot import
    benchmark.presets, so the perf module keeps copies: they must not drift)."""
    from agents.policy.perf import CPU_PPO, CPU_RENDERED_ENVS

    cpu = get_preset("cpu")
    assert CPU_RENDERED_ENVS == cpu.rendered_envs
    assert {k: cpu.ppo.for_rsl_rl()[k] for k in CPU_PPO} == CPU_PPO


def test_paper_presets_announce_the_papers_schedule(home, capsys):
    """``paper-schedule`` runs the paper's curricula and budget on the cpu preset's VAE (the same file, so the same
    latent cache); both paper presets announce that SWP-10 plays plain PointNav from episode 80 000."""
    from benchmark.run_plan import announce_schedule
    from curricula import make_curriculum

    _, bundle, _, _ = home
    paper, schedule, cpu = get_preset("paper"), get_preset("paper-schedule"), get_preset("cpu")
    assert (schedule.budget, schedule.curriculum_scale) == (paper.budget, paper.curriculum_scale)
    assert (schedule.vae_name, schedule.sensor, schedule.lattice_spacing) == (
        cpu.vae_name,
        cpu.sensor,
        cpu.lattice_spacing,
    )
    for preset in (paper, schedule):
        curriculum = make_curriculum("swp10", bundle.navmap, scale=preset.curriculum_scale)
        announce_schedule(curriculum, preset.budget, preset)
        assert "PointNav: from episode 80,000" in capsys.readouterr().out
