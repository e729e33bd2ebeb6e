"""Policy tests: the categorical distribution and paper network on rsl-rl, PPO on a toy corridor, checkpoints
(resume, mismatch, NaN), baselines, and (when tasks/curricula/perception are present) a real rendered run."""

from __future__ import annotations

import contextlib
import io

import pytest
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from agents.policy.agent import PolicyAgent
from agents.policy.config import train_cfg
from agents.policy.distribution import CategoricalDistribution
from agents.policy.errors import CheckpointMismatch, TrainingDiverged
from agents.policy.runner import NavRunner, latest_checkpoint

pytestmark = pytest.mark.usefixtures("one_torch_thread")


SMALL_NET = {"trunk_dims": [32, 32], "rnn_hidden_dim": 32, "head_dims": [32]}
CORRIDOR_INPUTS = {"goal_dims": 2, "latent_groups": 0, "goal_embed_dim": 0}  # the corridor obs is all "goal"


class Corridor(VecEnv):
    """1-D corridor of ``length`` cells, goal at the far end: 0 forward, 1 back, 2 stay; reward as PointNav."""

    def __init__(self, num_envs: int = 16, length: int = 6, max_steps: int = 20, nan_after: int | None = None):
        self.num_envs, self.num_actions, self.max_episode_length = num_envs, 1, max_steps
        self.device, self.cfg, self.length, self.nan_after = "cpu", {}, length, nan_after
        self.pos = torch.zeros(num_envs)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.successes: list[bool] = []
        self.steps = 0

    def get_observations(self) -> TensorDict:
        x = self.pos / self.length
        return TensorDict({"policy": torch.stack([1 - x, x], -1)}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        a = actions.squeeze(-1).long()
        old = self.pos.clone()
        self.pos = (self.pos + (a == 0).float() - (a == 1).float()).clamp(0, self.length)
        self.episode_length_buf += 1
        self.steps += 1
        success = self.pos >= self.length
        reward = (self.pos - old) - 0.01 + 10.0 * success.float()
        if self.nan_after is not None and self.steps > self.nan_after:
            reward = reward * float("nan")
        timeout = (self.episode_length_buf >= self.max_episode_length) & ~success
        done = success | timeout
        self.successes += success[done].tolist()
        self.pos[done] = 0
        self.episode_length_buf[done] = 0
        return self.get_observations(), reward, done.long(), {"time_outs": timeout.float()}

    # a tiny "curriculum" state, to check it travels in checkpoints
    def training_state(self) -> dict:
        return {"episodes": len(self.successes)}

    def load_training_state(self, state: dict) -> None:
        self.restored = state


def quiet_runner(env: VecEnv, run_dir, network=None, inputs=CORRIDOR_INPUTS, **kw) -> NavRunner:
    cfg = train_cfg(
        3,
        num_steps_per_env=16,
        save_interval=5,
        network=network or SMALL_NET,
        ppo={"num_mini_batches": 4, "learning_rate": 3e-3},
        inputs=inputs,
    )
    with contextlib.redirect_stdout(io.StringIO()):
        return NavRunner(env, cfg, run_dir, **kw)


def greedy_successes(runner: NavRunner, steps: int = 30) -> float:
    env = Corridor(num_envs=8)
    policy = runner.get_inference_policy()
    policy.reset()
    obs = env.get_observations()
    with torch.no_grad():
        for _ in range(steps):
            obs, _, done, _ = env.step(policy(obs))
            policy.reset(done)
    return sum(env.successes) / max(1, len(env.successes))


def test_categorical_distribution_contract():
    dist = CategoricalDistribution(1, num_categories=3)
    logits = torch.tensor([[0.0, 5.0, 0.0], [0.0, 0.0, 9.0]])
    dist.update(logits)
    sample = dist.sample()
    assert sample.shape == (2, 1) and sample.dtype == torch.float32
    assert set(sample.reshape(-1).tolist()) <= {0.0, 1.0, 2.0}
    assert torch.equal(dist.deterministic_output(logits), torch.tensor([[1.0], [2.0]]))
    lp = dist.log_prob(torch.tensor([[1.0], [2.0]]))
    assert lp.shape == (2,) and torch.allclose(lp, torch.log_softmax(logits, -1)[[0, 1], [1, 2]], atol=1e-5)
    assert dist.entropy.shape == (2,) and dist.std.shape == (2, 1)
    assert torch.allclose(dist.params[0].exp().sum(-1), torch.ones(2))
    kl = dist.kl_divergence(dist.params, (torch.zeros(2, 3),))
    assert kl.shape == (2,) and (kl > 0).all()
    with pytest.raises(ValueError):
        CategoricalDistribution(2)


def test_paper_network_shape(tmp_path):
    env = Corridor(num_envs=4)
    runner = quiet_runner(env, None, network={"trunk_dims": [512, 256], "rnn_hidden_dim": 256, "head_dims": [256]})
    actor = runner.alg.actor
    linears = [m for m in actor.trunk if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(2, 512), (512, 256)]
    assert all(isinstance(m, torch.nn.Tanh) for m in actor.trunk if not isinstance(m, torch.nn.Linear))
    assert actor.rnn.rnn.input_size == 256 and actor.rnn.rnn.hidden_size == 256
    head = [(m.in_features, m.out_features) for m in actor.mlp if isinstance(m, torch.nn.Linear)]
    assert head == [(256, 256), (256, 3)]
    critic_head = [(m.in_features, m.out_features) for m in runner.alg.critic.mlp if isinstance(m, torch.nn.Linear)]
    assert critic_head == [(256, 256), (256, 1)]
    assert runner.alg.gamma == 0.95 and runner.alg.clip_param == 0.1 and runner.alg.lam == 1.0
    assert isinstance(runner.alg.optimizer, torch.optim.Adam)
    # TorchScript export keeps the greedy action of the live model
    obs = env.get_observations()
    actor.reset()
    expected = actor(obs)[:1]
    jit = torch.jit.script(actor.as_jit())
    assert torch.equal(jit(obs["policy"][:1]), expected)


def test_goal_inputs_balance_embed_and_export():
    from agents.policy.model import GoalInputs

    x = torch.randn(8192, 2 * 64 + 4)
    balanced = GoalInputs(132, goal_dims=4, latent_groups=2)
    y = balanced(x)
    assert balanced.out_dim == 132 and torch.equal(y[:, 128:], x[:, 128:])  # the goal block is untouched
    for group in (y[:, :64], y[:, 64:128]):  # each latent group carries the variance of one input
        assert abs(float(group.var(0).sum()) - 1.0) < 0.1
    embedded = GoalInputs(132, goal_dims=4, goal_embed_dim=32)
    z = embedded(x)
    assert embedded.out_dim == 160 and torch.equal(z[:, :128], x[:, :128]) and z[:, 128:].abs().max() < 1
    with pytest.raises(ValueError, match="latent groups"):
        GoalInputs(131, goal_dims=4, latent_groups=2)
    # an embedded goal block keeps TorchScript export exact
    env = Corridor(num_envs=4)
    runner = quiet_runner(env, None, inputs={"goal_dims": 2, "latent_groups": 0, "goal_embed_dim": 8})
    actor = runner.alg.actor
    assert actor.trunk[0].in_features == 8
    obs = env.get_observations()
    actor.reset()
    expected = actor(obs)[:1]
    assert torch.equal(torch.jit.script(actor.as_jit())(obs["policy"][:1]), expected)


def test_ppo_learns_corridor_and_resumes(tmp_path):
    torch.manual_seed(0)
    env = Corridor()
    runner = quiet_runner(env, tmp_path)
    random_rate = greedy_successes(quiet_runner(Corridor(), None))  # untrained (near-uniform) policy
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(25)
    assert greedy_successes(runner) == 1.0 > random_rate + 0.5
    ckpt = latest_checkpoint(tmp_path / "checkpoints")
    assert ckpt is not None and ckpt.name == "model_24.pt"

    resumed_env = Corridor()
    resumed = quiet_runner(resumed_env, tmp_path)
    infos = resumed.load(ckpt)
    assert resumed.current_learning_iteration == 25
    assert resumed_env.restored == {"episodes": len(env.successes)} == infos["train_state"]
    with contextlib.redirect_stdout(io.StringIO()):
        resumed.learn(2)
    assert latest_checkpoint(tmp_path / "checkpoints").name == "model_26.pt"

    other = quiet_runner(Corridor(), None, network={"trunk_dims": [16, 16], "rnn_hidden_dim": 16, "head_dims": [16]})
    with pytest.raises(CheckpointMismatch, match="another model"):
        other.load(ckpt)


def test_nan_stops_and_keeps_last_good_checkpoint(tmp_path):
    env = Corridor(nan_after=16 * 7)  # iterations 0..6 are clean, iteration 7 sees NaN rewards
    runner = quiet_runner(env, tmp_path)
    with pytest.raises(TrainingDiverged, match="iteration 7") as err, contextlib.redirect_stdout(io.StringIO()):
        runner.learn(20)
    assert err.value.iteration == 7
    assert latest_checkpoint(tmp_path / "checkpoints").name == "model_5.pt"
    assert err.value.last_checkpoint.endswith("model_5.pt")


# -- real rendering: tasks env + curriculum + a (randomly initialised) twin VAE encoder ------------------------------


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    from scene_import import build_procedural
    from scene_import.render_device import require_render_device
    from tasks import make_episodes, save_episodes

    require_render_device()
    root = tmp_path_factory.mktemp("policy_home")
    bundle = build_procedural("quantico", 0, data_root=root)
    train = save_episodes(root / "train.json.gz", make_episodes(bundle, "train", 6, seed=0))
    return root, bundle, train


def rendered_vec(home, name: str = "pointnav", scale: float = 1e-4):
    from agents.perception import TwinEncoder, TwinVAE, make_config
    from agents.policy import NavVecEnv
    from curricula import make_curriculum
    from tasks import make_env

    root, bundle, train = home
    curriculum = make_curriculum(name, bundle.navmap, scale=scale)
    env = make_env(
        scene=bundle.name,
        episodes=train,
        split="train",
        num_envs=2,
        sensor_width=32,
        sensor_height=32,
        goal_provider=curriculum,
        data_root=root,
        seed=0,
    )
    encoder = TwinEncoder(TwinVAE(make_config("cpu")))
    return NavVecEnv(env, encoder, curriculum, env.max_episode_steps), curriculum


def test_vecenv_renders_encodes_and_drives_curriculum(home, tmp_path):
    from agents.baselines import OracleAgent
    from agents.evaluate import with_pose

    vec, curriculum = rendered_vec(home)
    obs = vec.get_observations()["policy"]
    nz = vec.encoder.nz
    assert obs.shape == (2, 2 * nz + 4) and torch.isfinite(obs).all()  # z_rgb, z_depth, rho, cos, sin, heading
    goal = obs[:, 2 * nz : 2 * nz + 3]
    assert torch.allclose(goal[:, 1] ** 2 + goal[:, 2] ** 2, torch.ones(2), atol=1e-5)
    oracle = OracleAgent(vec.env.navmap)
    raw_first = None
    logs, latents = [], [obs[:, :nz].clone()]
    for _ in range(400):
        rho, cos, sin = vec.get_observations()["policy"][:, 2 * nz : 2 * nz + 3].T
        raw_obs = {"pointgoal": torch.stack([rho, torch.atan2(sin, cos)], -1)}
        raw_first = raw_obs if raw_first is None else raw_first
        actions = oracle.act(with_pose(raw_obs, vec.last_info)).float()[:, None]
        td, reward, dones, extras = vec.step(actions)
        latents.append(td["policy"][:, :nz].clone())
        oracle.reset(dones.bool())
        assert extras["time_outs"].shape == (2,) and reward.shape == (2,)
        if "log" in extras:
            logs.append(extras["log"])
        if vec.total_episodes >= 2:
            break
    assert vec.total_episodes >= 2 and curriculum.stage_info()["episodes"] == vec.total_episodes
    assert torch.stack(latents).std(dim=0).mean() > 0.01  # frames change as the agent moves: real rendering
    assert {"Episode/success", "Episode/spl", "Curriculum/stage"} <= set(logs[0])
    assert sum(float(log["Episode/success"].sum()) for log in logs) >= 1  # the oracle reaches its goals

    # curriculum state and counters travel in the runner's checkpoints
    runner = quiet_runner(vec, tmp_path, inputs=None)  # the default input block over the real observation
    runner.save(str(tmp_path / "model_3.pt"))
    vec2, curriculum2 = rendered_vec(home)
    resumed = quiet_runner(vec2, tmp_path, inputs=None)
    resumed.load(tmp_path / "checkpoints" / "model_3.pt")
    assert resumed.current_learning_iteration == 1
    assert curriculum2.state_dict() == curriculum.state_dict()
    assert vec2.total_episodes == vec.total_episodes and len(vec2.history) == len(vec.history)
    agent = PolicyAgent.from_checkpoint(tmp_path / "checkpoints" / "model_3.pt", vec.encoder)
    assert agent.goal_encoding == "cos_sin"  # the checkpoint says how its goal input was encoded
    vec.close()
    vec2.close()


def test_run_refuses_bad_names_and_existing_folder(tmp_path):
    import argparse

    from astarnav_core.errors import AstarNavError
    from benchmark.run import check_task, run_config

    with pytest.raises(AstarNavError, match="tasks: pointnav, pointnav_tl"):
        check_task("pointgoal", "swp10")
    with pytest.raises(AstarNavError, match="curricula: pointnav"):
        check_task("pointnav", "swp99x")
    args = argparse.Namespace(
        task="pointnav",
        curriculum="swp10",
        preset="smoke",
        budget=None,
        seed=0,
        scene=None,
        name="r1",
        init=None,
        resume=None,
    )
    run_dir, cfg = run_config(args, tmp_path)
    assert cfg.budget == 2048 and cfg.scene == "quantico-0" and run_dir == tmp_path / "runs" / "r1"
    run_dir.mkdir(parents=True)
    with pytest.raises(AstarNavError, match="--resume r1"):
        run_config(args, tmp_path)
    with pytest.raises(AstarNavError, match="pass --init"):
        run_config(argparse.Namespace(**{**vars(args), "task": "pointnav_tl", "name": "r2"}), tmp_path)


def test_a_policy_fine_tuned_on_another_home_reads_the_source_vae_fine_tuned_there(tmp_path):
    """The paper's TL-SWP: the VAE of the new home starts from the source run's VAE (not from scratch, whose
    latent axes the policy could not read); the same home's VAE is used as it is."""
    import json

    from agents.perception import TwinVAE, make_config, read_vae_checkpoint, save_checkpoint, vae_path
    from benchmark.presets import get_preset
    from benchmark.run_vae import prepare_vae, run_vae_path, source_vae
    from scene_import import build_procedural
    from scene_import.bundle import sha256_file

    preset = get_preset("smoke")
    source_home = build_procedural("quantico", 0, data_root=tmp_path)
    new_home = build_procedural("pleasant", 0, data_root=tmp_path)
    source = vae_path(source_home, preset.vae_name)
    source.parent.mkdir(parents=True)
    save_checkpoint(source, TwinVAE(make_config("cpu", **preset.vae_overrides.given())))
    run = tmp_path / "runs" / "src"
    (run / "checkpoints").mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"vae": str(source)}))
    init = str(run / "checkpoints" / "model_3.pt")

    assert source_vae(init) == source and source_vae(None) is None
    assert source_vae(str(tmp_path / "loose.pt")) is None  # a checkpoint outside a run folder: no known VAE
    assert run_vae_path(source_home, preset, source) == source  # same home: its VAE as it is
    assert run_vae_path(new_home, preset, None) == vae_path(new_home, preset.vae_name)
    path, encoder = prepare_vae(new_home, preset, source_vae(init))
    assert path == new_home.path / "vae" / "smoke-from-quantico-0.safetensors"
    _, cfg, info = read_vae_checkpoint(path)
    assert info["init"] == "quantico-0/vae/" + source.name and info["scene"] == "pleasant-0"  # no machine's path
    assert info["init_sha256"] == sha256_file(source)
    assert cfg.scene_sha256 == new_home.sha256 and not vae_path(new_home, preset.vae_name).exists()
