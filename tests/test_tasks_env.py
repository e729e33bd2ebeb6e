"""PointNav-v1 rendering for real (CPU, 32x32): A* agent, walls, geometry, goals, vector env, errors."""

import math

import gymnasium as gym
import numpy as np
import pyastar2d
import pytest
import torch
from scipy import ndimage

import tasks
import tests.ext_plugins  # noqa: F401  (a plugin's env id, so that the round trip covers it too)
from scene_import import AstarNavError, build_procedural
from scene_import.sapien_scene import MAX_DEPTH, BundleViewer
from tasks import (
    MOVE_FORWARD,
    STOP,
    TURN_LEFT,
    Episode,
    TaskError,
    bundle_env,
    make_env,
    make_episodes,
    pointnav_env_ids,
    save_episodes,
)

SIZE = 32


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    return root, build_procedural("quantico", 0, data_root=root)


@pytest.fixture(scope="module")
def episodes(home):
    return make_episodes(home[1], "val", 3, seed=0)


@pytest.fixture(scope="module")
def env(home, episodes):
    root, bundle = home
    e = bundle_env(bundle, root, episodes, SIZE, split="val")
    yield e
    e.close()


def one_episode_env(home, ep, **kw):
    root, bundle = home
    return bundle_env(bundle, root, [ep], SIZE, split="val", **kw)


def astar_path(nav, start, goal):
    """A* (pyastar2d) on the navmap's free cells: world xy (K, 2) from start, ending at the goal."""
    weights = np.where(nav.free, 1.0, np.inf).astype(np.float32)
    cells = pyastar2d.astar_path(
        weights, tuple(nav.world_to_cell(start)), tuple(nav.world_to_cell(goal)), allow_diagonal=True
    )
    return np.concatenate([start[None], nav.cell_to_world(cells), goal[None]])


def line_of_sight(nav, a, b):
    t = np.linspace(0.0, 1.0, max(2, int(np.linalg.norm(b - a) / 0.02) + 1))[:, None]
    return bool(nav.is_free(a + t * (b - a)).all())


def follow(nav, path, pos, yaw, reach=2.0):
    """Turn towards, or step to, the farthest path point within ``reach`` m in line of sight."""
    k = int(np.argmin(np.linalg.norm(path - pos, axis=1)))
    target = path[min(k + 1, len(path) - 1)]
    for p in path[k + 1 :]:
        if np.linalg.norm(p - pos) > reach or not line_of_sight(nav, pos, p):
            break
        target = p
    turn = (math.atan2(target[1] - pos[1], target[0] - pos[0]) - yaw + math.pi) % (2 * math.pi) - math.pi
    return MOVE_FORWARD if abs(turn) <= math.radians(5) else (TURN_LEFT if turn > 0 else 2)


def test_astar_agent_succeeds_with_high_spl(env, home, episodes):
    nav = home[1].navmap
    obs, info = env.reset(seed=0)
    results = []
    for _ in range(len(episodes)):
        ep = episodes[int(info["episode_index"][0])]
        path = astar_path(nav, ep.start_xy, ep.goal_xy)
        pos, yaw = info["positions"][0].numpy(), float(obs["heading"][0, 0])
        for _ in range(500):
            obs, reward, term, trunc, info = env.step(torch.tensor([follow(nav, path, pos, yaw)]))
            pos, yaw = info["positions"][0].numpy(), float(info["yaw"][0])
            if info["done_mask"][0]:
                results.append({k: float(v[0]) for k, v in info["episode"].items()})
                info["positions"] = info["next_positions"]
                break
    assert len(results) == len(episodes)
    assert all(r["success"] == 1.0 for r in results)
    assert np.mean([r["spl"] for r in results]) > 0.9
    for r, ep in zip(results, episodes, strict=True):
        assert r["geodesic_distance"] == pytest.approx(ep.geodesic_distance, abs=0.05)
        assert r["distance_to_goal"] < 0.2 and r["path_length"] >= r["geodesic_distance"] - 0.2
        geo = r["geodesic_distance"]
        assert r["spl"] == pytest.approx(geo / max(geo, r["path_length"]))


def test_forward_into_wall_collides_and_fails(home):
    _, bundle = home
    nav = bundle.navmap
    # a free cell whose +x neighbour 0.15 m away is blocked: facing +x, a forward move cannot slide (dy = 0)
    free = nav.free
    blocked_ahead = free[:-3] & ~free[3:]
    i, j = np.argwhere(blocked_ahead & (ndimage.distance_transform_edt(free)[:-3] > 2))[0]
    start = nav.cell_to_world(np.array([i, j]))
    goal = nav.sample_free(np.random.default_rng(0), 1, island=nav.island_at(start))[0]
    ep = Episode("wall", bundle.name, start, 0.0, goal, 5.0, floor_z=nav.floor_z, scene_sha256=bundle.sha256)
    e = one_episode_env(home, ep)
    e.reset(seed=0)
    steps = 0
    while True:
        obs, reward, term, trunc, info = e.step(torch.tensor([MOVE_FORWARD]))
        steps += 1
        if info["done_mask"][0]:
            break
    e.close()
    assert steps == 500 and bool(trunc[0]) and not bool(term[0])
    m = {k: float(v[0]) for k, v in info["episode"].items()}
    assert m["success"] == 0.0 and m["spl"] == 0.0 and m["steps"] == 500
    assert m["collisions"] == 500 and m["path_length"] == pytest.approx(0.0)
    np.testing.assert_allclose(info["positions"][0].numpy(), start, atol=1e-5)
    assert float(reward[0]) == pytest.approx(-0.01)


def test_pointgoal_heading_and_frames_agree_with_geometry(env, home, episodes):
    root, bundle = home
    obs, info = env.reset(seed=0)
    ep = episodes[0]
    vec = ep.goal_xy - ep.start_xy
    assert float(obs["heading"][0, 0]) == pytest.approx(ep.start_yaw, abs=1e-5)
    rho, phi = obs["pointgoal"][0].tolist()
    assert rho == pytest.approx(np.linalg.norm(vec), abs=1e-4)
    want = (math.atan2(vec[1], vec[0]) - ep.start_yaw + math.pi) % (2 * math.pi) - math.pi
    assert phi == pytest.approx(want, abs=1e-4)
    # the env's camera sees what a plain SAPIEN camera at the same pose sees
    frame = BundleViewer(bundle, SIZE, SIZE).view(ep.start_xy, ep.start_yaw)
    assert obs["rgb"].dtype == torch.uint8 and obs["rgb"].shape == (1, SIZE, SIZE, 3)
    assert obs["depth"].dtype == torch.float32 and obs["depth"].shape == (1, SIZE, SIZE, 1)
    assert np.abs(obs["rgb"][0].numpy().astype(int) - frame.rgb.astype(int)).mean() < 2.0
    np.testing.assert_allclose(obs["depth"][0].numpy(), frame.depth, atol=0.02)
    depth = obs["depth"][0].numpy()
    assert 0.05 < depth.min() < depth.max() <= MAX_DEPTH and obs["rgb"].float().std() > 5
    # a left turn adds 10 deg to the heading and takes 10 deg off the goal bearing
    obs, _, _, _, info = env.step(torch.tensor([TURN_LEFT]))
    assert float(obs["heading"][0, 0]) == pytest.approx(ep.start_yaw + math.radians(10), abs=1e-5)
    assert float(obs["pointgoal"][0, 1]) == pytest.approx(want - math.radians(10), abs=1e-4)


def test_waypoints_switch_and_reward(home):
    _, bundle = home
    nav = bundle.navmap
    # a start in open space, a waypoint 0.5 m ahead, the goal further on
    clear = ndimage.distance_transform_edt(nav.free) * nav.resolution
    start = nav.cell_to_world(np.argwhere(clear > 1.2)[0])
    mid, goal = start + [0.5, 0.0], start + [1.0, 0.0]

    class TwoGoals:
        def goal_sequence(self, start_xy, goal_xy):
            return np.stack([mid, goal_xy])

    ep = Episode("wp", bundle.name, start, 0.0, goal, 1.0, floor_z=nav.floor_z, scene_sha256=bundle.sha256)
    e = one_episode_env(home, ep, goal_provider=TwoGoals())
    assert isinstance(TwoGoals(), tasks.GoalProvider)
    obs, info = e.reset(seed=0)
    assert float(obs["pointgoal"][0, 0]) == pytest.approx(0.5, abs=1e-4)
    _, r1, _, _, info = e.step(torch.tensor([MOVE_FORWARD]))
    assert float(r1[0]) == pytest.approx(0.25 - 0.01, abs=0.02)
    obs, r2, term, _, info = e.step(torch.tensor([MOVE_FORWARD]))  # at the waypoint: switch to the goal
    assert int(info["goal_index"][0]) == 1 and not bool(term[0])
    assert float(obs["pointgoal"][0, 0]) == pytest.approx(0.5, abs=1e-4)
    _, _, _, _, info = e.step(torch.tensor([MOVE_FORWARD]))
    assert "episode" not in info  # 0.25 m from the goal: not yet
    _, r4, term, _, info = e.step(torch.tensor([MOVE_FORWARD]))  # at the goal: success
    e.close()
    assert bool(term[0]) and float(info["episode"]["success"][0]) == 1.0
    assert float(r4[0]) == pytest.approx(0.25 - 0.01 + 10.0, abs=0.02)
    assert float(info["episode"]["spl"][0]) == pytest.approx(1.0, abs=0.03)


def test_two_envs_stop_action_auto_reset(home, episodes):
    root, bundle = home
    e = bundle_env(bundle, root, episodes, SIZE, split="val", num_envs=2, stop_action=True)
    assert e.num_envs == 2 and e.num_actions == 4
    obs, info = e.reset(seed=0)
    assert info["episode_index"].tolist() == [0, 1]
    obs2, reward, term, trunc, info = e.step(torch.tensor([STOP, TURN_LEFT]))
    assert term.tolist() == [True, False] and info["done_mask"].tolist() == [True, False]
    assert info["episode"]["success"][0] == 0.0 and info["episode"]["episode_index"][0] == 0
    assert info["episode_index"].tolist() == [2, 1]  # env 0 auto-reset to the next episode in order
    assert float(obs2["pointgoal"][0, 0]) == pytest.approx(
        np.linalg.norm(episodes[2].goal_xy - episodes[2].start_xy), abs=1e-4
    )
    np.testing.assert_allclose(info["next_positions"][0].numpy(), episodes[2].start_xy, atol=1e-5)
    assert float(info["next_yaw"][0]) == pytest.approx(episodes[2].start_yaw, abs=1e-5)  # the new episode's pose
    with pytest.raises(TaskError, match="action out of range"):
        e.step(torch.tensor([4, 0]))
    with pytest.raises(TaskError, match="expected 2 actions"):
        e.step(torch.tensor([0]))
    e.close()


def test_gym_make_registration_and_bad_input(home, episodes, tmp_path):
    root, bundle = home
    path = save_episodes(tmp_path / "val.json.gz", episodes)
    assert "PointNav-v1" in gym.registry and "PointNavTL-v1" not in gym.registry  # the transfer is PointNav-v1
    env = gym.make(
        "PointNav-v1",
        scene=bundle.name,
        episodes=str(path),
        data_root=root,
        obs_mode="rgb+depth",
        sensor_width=SIZE,
        sensor_height=SIZE,
    )
    obs, _ = env.reset(seed=1)
    assert set(obs) == {"rgb", "depth", "pointgoal", "heading"}
    obs, reward, term, trunc, info = env.step(torch.tensor([TURN_LEFT]))
    assert reward.shape == (1,) and "spl" in info and env.unwrapped.single_action_space.n == 3
    with pytest.raises(TaskError, match="action out of range"):
        env.step(torch.tensor([3]))
    env.close()
    with pytest.raises(AstarNavError, match="unknown scene 'nowhere'"):
        make_env(scene="nowhere", data_root=root)
    other = build_procedural("pleasant", 0, data_root=root)
    with pytest.raises(TaskError, match="is for scene 'quantico-0'"):
        make_env(scene=other.name, episodes=path, data_root=root, sensor_width=SIZE, sensor_height=SIZE)


def tensors(tree, key: str = "") -> list[tuple[str, torch.Tensor]]:
    """(path, tensor) leaves of nested tuples and dicts of tensors."""
    if isinstance(tree, torch.Tensor):
        return [(key, tree)]
    items = tree.items() if isinstance(tree, dict) else enumerate(tree)
    return [leaf for k, v in items for leaf in tensors(v, f"{key}/{k}")]


@pytest.mark.parametrize("env_id", pointnav_env_ids())  # every registered id, tests.ext_plugins' included
def test_state_round_trip_replays_the_same_steps(home, episodes, env_id):
    """get_state_dict, steps, set_state_dict, the same steps: identical observations, rewards and metrics."""
    root, bundle = home
    e = bundle_env(bundle, root, episodes, SIZE, stop_action=True, seed=0, env_id=env_id)
    inner = e.envs[0]
    e.reset(seed=0)
    rng = np.random.default_rng(0)  # forward-heavy: walls, slides, goals reached
    actions = [torch.tensor([0 if rng.random() < 0.7 else int(rng.integers(1, 3))]) for _ in range(40)]
    for a in actions[:10]:
        e.step(a)
    state = inner.get_state_dict()
    runs = []
    for _ in range(2):
        inner.set_state_dict(state)
        runs.append([tensors(inner.step(a)[:3]) + tensors(inner.evaluate()) for a in actions[10:]])
    moved = float(inner.evaluate()["path_length"][0]) + float(state["nav"]["path"][0])
    e.close()
    for a, b in zip(*runs, strict=True):
        assert [k for k, _ in a] == [k for k, _ in b]
        assert all(x.dtype == y.dtype and torch.equal(x, y) for (_, x), (_, y) in zip(a, b, strict=True))
    assert moved > 0
