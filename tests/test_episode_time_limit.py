"""The per-episode time limit counts the playing process's CPU time, not wall time: an agent that waits (as when
other jobs load the machine) is not failed for it, one that burns CPU past the limit is; every step calls
``on_step`` (the leaderboard's heartbeat)."""

from __future__ import annotations

import time

import pytest
import torch

from agents.evaluate import play_episodes
from agents.results import AgentFault
from scene_import import build_procedural
from tasks import make_env, make_episodes
from tasks.motion import TURN_LEFT

LIMIT_S = 0.5


class TurningAgent:
    """Turns left every step, spending ``wait_s`` asleep or ``spin_s`` computing first."""

    def __init__(self, wait_s: float = 0.0, spin_s: float = 0.0) -> None:
        self.wait_s, self.spin_s = wait_s, spin_s

    def act(self, obs: dict) -> torch.Tensor:
        time.sleep(self.wait_s)
        end = time.process_time() + self.spin_s
        while time.process_time() < end:  # busy: this process's CPU time runs
            continue
        return torch.tensor([TURN_LEFT])

    def reset(self, done_mask: torch.Tensor) -> None:
        """Nothing to forget between episodes."""


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    root = tmp_path_factory.mktemp("home")
    bundle = build_procedural("quantico", 0, data_root=root)
    env = make_env(bundle.name, make_episodes(bundle, "val", 1, seed=0), "val", data_root=root, obs_mode="state_dict")
    env.max_episode_steps = 8
    yield env
    env.close()


def test_waiting_agent_is_not_failed_by_wall_time(env):
    steps = []
    start = time.monotonic()
    result = play_episodes(env, TurningAgent(wait_s=0.1), 1, episode_s=LIMIT_S, on_step=lambda: steps.append(1))
    assert time.monotonic() - start > LIMIT_S  # wall time past the limit, CPU time under it
    assert len(result.episodes) == 1 and result.episodes[0]["steps"] == 8.0
    assert len(steps) == 8


def test_agent_burning_cpu_past_the_limit_is_failed(env):
    with pytest.raises(AgentFault) as err:
        play_episodes(env, TurningAgent(spin_s=0.1), 1, episode_s=LIMIT_S)
    assert err.value.reason == "episode time limit" and "ran past 0.5 s" in err.value.detail
