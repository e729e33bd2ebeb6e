"""One episode lifecycle (``tasks.lifecycle.NavBatchEnv``): the rendered batched env (SAPIEN on the CPU, 16 px)
and the cached env (a real latent cache of a random VAE), given the same episodes and actions, end, truncate,
auto-reset and report ``info`` identically, step for step; episodes are chosen by one ``EpisodeOrder``."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.perception import TwinEncoder, TwinVAE, make_config, save_checkpoint
from agents.perception.latent_cache import open_cache
from agents.perception.lattice import LatticeSpec
from agents.policy.cached_env import CachedPointNavEnv
from curricula import make_curriculum
from tasks import bundle_env, make_episodes
from tasks.episode_order import EpisodeOrder

SIZE = 16
EPISODE_STEPS = 40

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def rooms(tmp_path_factory):
    """Two 3 x 3 m rooms joined by a door, a latent cache on a 1 m lattice, and a dozen training episodes."""
    from scene_import import import_mesh
    from tests.scene_fixtures import two_rooms

    root = tmp_path_factory.mktemp("lifecycle")
    two_rooms(door_width=0.9).export(root / "two-rooms.glb")
    bundle = import_mesh(root / "two-rooms.glb", "two-rooms", data_root=root)
    vae = bundle.path / "vae" / "test.safetensors"
    torch.manual_seed(0)
    save_checkpoint(vae, TwinVAE(make_config("cpu", width=32)))
    cache = open_cache(bundle, vae, TwinEncoder.load(vae, use_mu=True), LatticeSpec(1.0), progress=False)
    return root, bundle, cache, make_episodes(bundle, "train", 12, seed=0)


def pair(rooms, stop_action: bool):
    """The rendered and the cached env over the same episodes, each with its own WP-3 curriculum."""
    root, bundle, cache, episodes = rooms
    wp3 = make_curriculum("wp3", bundle.navmap)
    rendered = bundle_env(bundle, root, episodes, SIZE, num_envs=2, goal_provider=wp3, stop_action=stop_action, seed=4)
    cached = CachedPointNavEnv(
        bundle,
        episodes,
        cache,
        2,
        goal_provider=make_curriculum("wp3", bundle.navmap),
        stop_action=stop_action,
        seed=4,
        snap_yaw=False,
    )
    for env in (rendered, cached):
        env.max_episode_steps = EPISODE_STEPS
    return rendered, cached


def seek(obs: dict, rng: np.random.Generator, stop_action: bool) -> torch.Tensor:
    """Env 0 mostly turns towards its current goal and walks to it, stopping there with ``stop_action`` (so its
    episodes succeed, or fail by a random STOP), env 1 moves at random (so its episodes run out of steps)."""
    rho, phi = obs["pointgoal"].unbind(-1)
    towards = torch.where(phi.abs() < 0.1, 0, torch.where(phi > 0, 1, 2))
    if stop_action:
        towards = torch.where(rho < 0.15, 3, towards)
    random = torch.as_tensor(rng.integers(0, [4 if stop_action else 3, 3]))
    return torch.where(torch.as_tensor(rng.random(len(phi)) < np.array([0.2, 1.0])), random, towards)


def assert_same(a: dict, b: dict, path: str = "info") -> None:
    """The same keys and exactly equal tensors, recursively."""
    assert set(a) == set(b), f"{path}: keys {sorted(set(a) ^ set(b))}"
    for k in a:
        if isinstance(a[k], dict):
            assert_same(a[k], b[k], f"{path}/{k}")
        else:
            assert a[k].dtype == b[k].dtype and torch.equal(a[k], b[k]), f"{path}/{k}: {a[k]} != {b[k]}"


@pytest.mark.parametrize("stop_action", [False, True])
def test_rendered_and_cached_envs_share_one_lifecycle(rooms, stop_action: bool):
    rendered, cached = pair(rooms, stop_action)
    (o_r, i_r), (o_c, i_c) = rendered.reset(seed=4), cached.reset(seed=4)
    assert_same(i_r, i_c, "reset")
    assert "rgb" in o_r and "posterior" in o_c  # the observations differ, the lifecycle does not
    rng = np.random.default_rng(1)
    ended = {"terminated": 0, "truncated": 0}
    for t in range(90):
        if t == 60:  # a reset with a new seed restarts both episode orders alike
            (o_r, i_r), (_, i_c) = rendered.reset(seed=9), cached.reset(seed=9)
            assert_same(i_r, i_c, "reset")
        a = seek(o_r, rng, stop_action)
        o_r, r_r, term_r, trunc_r, i_r = rendered.step(a)
        o_c, r_c, term_c, trunc_c, i_c = cached.step(a)
        assert torch.equal(term_r, term_c) and torch.equal(trunc_r, trunc_c) and torch.equal(r_r, r_c)
        assert torch.equal(o_r["pointgoal"], o_c["pointgoal"]) and torch.equal(o_r["heading"], o_c["heading"])
        assert_same(i_r, i_c)
        assert torch.equal(i_r["done_mask"], term_r | trunc_r)
        ended["terminated"] += int(term_r.sum())
        ended["truncated"] += int(trunc_r.sum())
        if "episode" in i_r:
            steps = i_r["episode"]["steps"][i_r["done_mask"]]
            assert bool((steps <= EPISODE_STEPS).all()) and bool(
                (steps[trunc_r[i_r["done_mask"]]] == EPISODE_STEPS).all()
            )
    rendered.close()
    assert ended["terminated"] > 0 and ended["truncated"] > 0, ended  # both ways out of an episode were taken


def test_episodes_are_chosen_by_one_order(rooms):
    """The batched envs and a PointNavEnv reset without an episode index draw the same indices as an
    ``EpisodeOrder``: random on the train split (n at once = n one by one), the file's order elsewhere."""
    root, bundle, cache, episodes = rooms
    together, one_by_one = EpisodeOrder(12, True, 3), EpisodeOrder(12, True, 3)
    assert together.next(7) == sum((one_by_one.next(1) for _ in range(7)), [])
    cached = CachedPointNavEnv(bundle, episodes, cache, 3, seed=3)
    _, info = cached.reset()
    assert info["episode_index"].tolist() == EpisodeOrder(12, True, 3).next(3)
    env = bundle_env(bundle, root, episodes, SIZE, split="val", obs_mode="none")
    sub = env.envs[0]  # the ManiSkill env itself, reset with no episode index: file order on the val split
    picked = []
    for seed in (0, None, None, 0):
        sub.reset(seed=seed)
        picked.append(int(sub.core.episode_idx[0]))
    assert picked == [0, 1, 2, 0]
    env.close()
