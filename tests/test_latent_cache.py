"""The latent observation cache, built for real (SAPIEN on the CPU, a 32 px VAE, a coarse 1 m lattice), and the
cached training env: latents equal the encoder's on rendered views, interpolation weights, resumable builds,
refusal of a cache of another VAE, and the same task dynamics as the rendered env."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import agents.perception.latent_cache as lc
from agents.perception import TwinEncoder, TwinVAE, make_config, save_checkpoint
from agents.perception.latent_cache import LatentCacheMismatch, open_cache
from agents.perception.lattice import Lattice, LatticeSpec
from agents.policy.cached_env import CachedPointNavEnv
from scene_import.sapien_scene import BundleViewer
from tasks import bundle_env, make_episodes

SIZE = 32
SPEC = LatticeSpec(spacing=1.0)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def random_vae(path, seed: int = 0):
    torch.manual_seed(seed)
    save_checkpoint(path, TwinVAE(make_config("cpu", width=SIZE)))
    return path


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    from scene_import import build_procedural

    root = tmp_path_factory.mktemp("cache_home")
    bundle = build_procedural("quantico", 0, data_root=root)
    vae = random_vae(bundle.path / "vae" / "test.safetensors")
    encoder = TwinEncoder.load(vae, use_mu=True)
    return root, bundle, vae, encoder, open_cache(bundle, vae, encoder, SPEC, progress=False)


def test_cached_latents_equal_the_encoder_on_rendered_views(home):
    _, bundle, _, encoder, cache = home
    lattice = cache.lattice
    nodes = [0, lattice.num_nodes // 2, lattice.num_nodes - 1]
    yaws = np.deg2rad([0.0, 130.0, 350.0])
    viewer = BundleViewer(bundle, SIZE, SIZE)
    frames = [viewer.view(lattice.nodes_xy[i], float(y)) for i, y in zip(nodes, yaws, strict=True)]
    (mu_r, lv_r), (mu_d, lv_d) = encoder.encode_dist(
        np.stack([f.rgb for f in frames]), np.stack([f.depth for f in frames])
    )
    got = cache.lookup(
        torch.as_tensor(lattice.nodes_xy[nodes], dtype=torch.float32), torch.as_tensor(yaws, dtype=torch.float32)
    )
    want = torch.stack([mu_r, lv_r, mu_d, lv_d], dim=1)
    assert got.shape == want.shape
    assert torch.allclose(got, want, atol=2e-3, rtol=2e-3)  # float16 storage
    assert float(want[:, 0].std()) > 1e-3  # the views differ: the check is not of a constant


def test_lattice_weights_are_exact_on_nodes_and_headings_and_blend_between():
    from scene_import import NavMap

    free = np.ones((9, 9), dtype=bool)
    nav = NavMap(free=free, origin=np.zeros(2), resolution=0.05, floor_z=0.0, obstacles=~free)
    lattice = Lattice(nav, LatticeSpec(spacing=0.1))
    a, b = lattice.nodes_xy[lattice.grid[1, 1]], lattice.nodes_xy[lattice.grid[2, 1]]
    xy = torch.tensor(np.stack([a, (a + b) / 2]), dtype=torch.float32)
    yaw = torch.tensor([np.deg2rad(20.0), np.deg2rad(25.0)], dtype=torch.float32)
    ids, heads, w = lattice.weights(xy, yaw)
    assert torch.allclose(w.sum(dim=(1, 2)), torch.ones(2))
    assert float(w[0].max()) == pytest.approx(1.0) and int(heads[0, 0]) == 2
    assert int(ids[0, int(w[0].sum(1).argmax())]) == lattice.grid[1, 1]
    per_node = w[1].sum(dim=1)
    assert sorted(per_node.tolist())[-2:] == pytest.approx([0.5, 0.5], abs=1e-5)
    assert w[1].sum(dim=0).tolist() == pytest.approx([0.5, 0.5], abs=1e-5)  # halfway between 20 and 30 deg


def test_a_killed_build_resumes_at_its_last_chunk(home, tmp_path, monkeypatch):
    _, bundle, _, encoder, _ = home
    vae = random_vae(tmp_path / "resume.safetensors", seed=1)
    monkeypatch.setattr(lc, "CHUNK_NODES", 16)
    real, calls = lc._encode_chunk, []

    def crash_on_third(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt("killed")
        return real(*a, **k)

    monkeypatch.setattr(lc, "_encode_chunk", crash_on_third)
    with pytest.raises(KeyboardInterrupt):
        open_cache(bundle, vae, encoder, SPEC, progress=False)
    assert not (lc.cache_dir(vae) / "cache.json").exists()  # no half cache is ever usable
    monkeypatch.setattr(lc, "_encode_chunk", lambda *a, **k: (calls.append(1), real(*a, **k))[1])
    calls.clear()
    cache = open_cache(bundle, vae, encoder, SPEC, progress=False)
    n_chunks = -(-cache.lattice.num_nodes // 16)
    assert len(calls) == n_chunks - 2  # the two finished chunks were kept
    whole = open_cache(bundle, vae, encoder, SPEC, rebuild=True, progress=False)
    assert torch.equal(cache.table, whole.table)


def test_a_cache_of_another_vae_is_refused_with_the_rebuild_flag(home, tmp_path):
    _, bundle, _, _, _ = home
    vae = random_vae(tmp_path / "other.safetensors", seed=2)
    encoder = TwinEncoder.load(vae, use_mu=True)
    open_cache(bundle, vae, encoder, SPEC, progress=False)
    random_vae(vae, seed=3)  # the checkpoint is retrained in place
    with pytest.raises(LatentCacheMismatch, match=r"another VAE.*--rebuild-cache"):
        open_cache(bundle, vae, encoder, SPEC, progress=False)
    with pytest.raises(LatentCacheMismatch, match=r"another .*lattice"):
        open_cache(bundle, vae, encoder, LatticeSpec(spacing=0.5), progress=False)
    assert open_cache(bundle, vae, encoder, SPEC, rebuild=True, progress=False).lattice.num_nodes > 0


def test_cached_env_plays_the_rendered_env_step_for_step(home):
    root, bundle, _, _, cache = home
    episodes = make_episodes(bundle, "val", 4, seed=0)
    rendered = bundle_env(bundle, root, episodes, SIZE, split="val", num_envs=2, seed=0, shuffle=False)
    cached = CachedPointNavEnv(bundle, episodes, cache, 2, seed=0, shuffle=False, snap_yaw=False)
    rng = np.random.default_rng(0)
    (o_r, i_r), (o_c, i_c) = rendered.reset(seed=0), cached.reset(seed=0)
    for _ in range(120):
        assert torch.equal(o_r["pointgoal"], o_c["pointgoal"]) and torch.equal(
            i_r["episode_index"], i_c["episode_index"]
        )
        a = torch.as_tensor(rng.choice(3, size=2, p=[0.6, 0.2, 0.2]))
        o_r, r_r, t_r, u_r, i_r = rendered.step(a)
        o_c, r_c, t_c, u_c, i_c = cached.step(a)
        assert torch.equal(r_r, r_c) and torch.equal(t_r, t_c) and torch.equal(u_r, u_c)
        assert torch.equal(i_r["positions"], i_c["positions"]) and torch.equal(i_r["yaw"], i_c["yaw"])
        if "episode" in i_r:
            for k in ("success", "spl", "collisions", "path_length"):
                assert torch.equal(i_r["episode"][k][i_r["done_mask"]], i_c["episode"][k][i_c["done_mask"]])
    rendered.close()
    assert o_c["posterior"].shape == (2, 4, cache.nz)
    assert float(cached.core.collisions.sum() + cached.core.path.sum()) > 0


@pytest.mark.slow
def test_a_policy_trained_on_the_cache_scores_the_same_rendered(home):
    """Train on cached latents (0.25 m lattice), then play the same held-out episodes on the cache and rendered:
    the SPLs agree (the full-size figure, 500 episodes, is in the README)."""
    import contextlib
    import io

    from agents.baselines import RandomAgent
    from agents.evaluate import evaluate
    from agents.policy import NavRunner, NavVecEnv, PolicyAgent, train_cfg
    from benchmark.presets import get_preset

    root, bundle, vae, encoder, _ = home
    cache = open_cache(bundle, vae, encoder, LatticeSpec(spacing=0.25), rebuild=True, progress=False)
    pool = make_episodes(bundle, "train", 600, seed=1)
    short = [e for e in pool if 1.0 <= e.geodesic_distance <= 4.0]
    train, test = short[:-48], short[-48:]
    env = CachedPointNavEnv(bundle, train, cache, 16, seed=0)
    env.max_episode_steps = 100
    vec = NavVecEnv(env, encoder, None, 100, seed=0)
    cfg = train_cfg(3, 32, save_interval=10**6, ppo=get_preset("smoke").ppo.for_rsl_rl())
    with contextlib.redirect_stdout(io.StringIO()):
        runner = NavRunner(vec, cfg, None)
        runner.learn(100)

    def score(agent, cached: bool) -> dict:
        env = (
            CachedPointNavEnv(bundle, test, cache, 4, seed=0, shuffle=False, snap_yaw=False)
            if cached
            else bundle_env(bundle, root, test, SIZE, split="test", num_envs=4, seed=0, shuffle=False)
        )
        env.max_episode_steps = 100
        out = evaluate(env, agent, len(test), seed=0, progress=False).summary()
        env.close()
        return out

    policy = PolicyAgent(runner.alg.get_policy(), encoder)
    on_cache, rendered = score(policy, True), score(policy, False)
    random = score(RandomAgent(3, seed=0), False)
    print(f"SPL cached {on_cache['spl']:.3f} rendered {rendered['spl']:.3f} random {random['spl']:.3f}")
    assert rendered["success"] >= random["success"] + 0.3  # it learned, so the comparison means something
    assert abs(on_cache["spl"] - rendered["spl"]) <= 0.06
