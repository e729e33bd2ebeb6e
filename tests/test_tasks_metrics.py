"""tasks.metrics against hand-computed values (habitat-lab definitions)."""

import numpy as np
import pytest
import torch

from tasks import metrics


def straight_line_distance(goal):
    return lambda xy: np.linalg.norm(np.asarray(xy) - goal, axis=-1)


def test_success_threshold_is_strict_and_respects_stop():
    assert metrics.success(0.19) == 1.0
    assert metrics.success(0.2) == 0.0
    assert metrics.success(0.1, stop_called=False) == 0.0
    assert metrics.success(0.1, stop_called=True) == 1.0


def test_spl_and_softspl_hand_values():
    # l = 4 m, the agent walked 5 m and succeeded: SPL = 4 / 5
    assert metrics.spl(1.0, 4.0, 5.0) == pytest.approx(0.8)
    # a path shorter than l (straight line below the geodesic) is capped at 1
    assert metrics.spl(1.0, 4.0, 3.0) == pytest.approx(1.0)
    assert metrics.spl(0.0, 4.0, 5.0) == 0.0
    # failed 1 m short after walking 6 m: soft = 1 - 1/4, ratio 4/6
    assert metrics.softspl(1.0, 4.0, 6.0) == pytest.approx(0.75 * 4 / 6)
    # ending farther than the start gives zero progress, not negative
    assert metrics.softspl(5.0, 4.0, 2.0) == 0.0


def test_torch_batch_matches_floats():
    d_t = torch.tensor([0.1, 1.0, 5.0])
    geo = torch.tensor([4.0, 4.0, 4.0])
    p = torch.tensor([5.0, 6.0, 2.0])
    s = metrics.success(d_t)
    assert s.tolist() == [1.0, 0.0, 0.0]
    assert metrics.spl(s, geo, p).tolist() == pytest.approx([0.8, 0.0, 0.0])
    assert metrics.softspl(d_t, geo, p).tolist() == pytest.approx([0.975 * 0.8, 0.75 * 4 / 6, 0.0])


def test_trajectory_metrics_hand_made_paths():
    goal = np.array([3.0, 0.0])
    dist = straight_line_distance(goal)
    # straight to the goal in 0.25 m steps, stopping 0.1 m short: p = 2.9, l = 3
    straight = np.stack([np.linspace(0.0, 2.9, 13), np.zeros(13)], axis=-1)
    m = metrics.trajectory_metrics(straight, dist, collisions=0)
    assert m["success"] == 1.0
    assert m["path_length"] == pytest.approx(2.9)
    assert m["spl"] == pytest.approx(1.0)
    assert m["softspl"] == pytest.approx(1.0 - 0.1 / 3.0)
    assert m["steps"] == 12
    # a detour: up 1 m, across 3 m, down 1 m reaches the goal: p = 5, SPL = 3/5
    detour = np.array([[0, 0], [0, 1], [3, 1], [3, 0]], dtype=float)
    m = metrics.trajectory_metrics(detour, dist, collisions=2)
    assert (m["success"], m["spl"], m["path_length"], m["collisions"]) == (1.0, pytest.approx(0.6), 5.0, 2.0)
    # stuck: never moves, fails, softspl 0
    stuck = np.zeros((10, 2))
    m = metrics.trajectory_metrics(stuck, dist)
    assert (m["success"], m["spl"], m["softspl"], m["distance_to_goal"]) == (0.0, 0.0, 0.0, 3.0)
