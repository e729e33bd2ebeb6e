"""Greedy against sampled actions: one run's policy on the first episodes of its own test file, rendered.

    .venv/bin/python bench/sampled_actions.py RUN [RUN ...] [--episodes 100] [--data-root DIR]

The benchmarks' protocol plays the most probable action (greedy, as ``agents.policy.PolicyAgent`` does);
habitat-baselines' evaluation samples from the policy (``deterministic=False``). A greedy recurrent policy that
runs into a wall sees the same view again and can repeat the same action until the episode's 500 steps run
out; a sampled one gets away. This prints both on the same episodes, per run: SPL, success, collisions, and the
episodes stuck (500 steps, under 3 m of path).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import torch

from agents.policy import PolicyAgent
from agents.policy.vecenv import encode_observation
from astarnav_core.paths import data_root
from benchmark.run_config import load_run_config
from benchmark.run_evaluate import evaluate_in_process
from benchmark.run_inputs import load_inputs
from benchmark.rundir import run_path

STUCK_PATH_M = 3.0


class SampledPolicyAgent(PolicyAgent):
    """The run's policy with actions drawn from its distribution (rsl-rl's sampling; torch's seeded RNG)."""

    @torch.no_grad()
    def act(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        x = encode_observation(self.encoder, obs, self.goal_encoding)
        return self.actor(x, stochastic_output=True).reshape(-1).long()


def summary(episodes: list[dict]) -> list[str]:
    stuck = sum(1 for e in episodes if e["success"] < 0.5 and e["steps"] >= 500 and e["path_length"] < STUCK_PATH_M)
    mean = {k: statistics.mean(e[k] for e in episodes) for k in ("spl", "success", "collisions")}
    return [f"{mean['spl']:.3f}", f"{mean['success']:.3f}", f"{mean['collisions']:.0f}", str(stuck)]


def play(run_dir: Path, root: Path, episodes: int, sampled: bool) -> list[dict]:
    cfg = load_run_config(run_dir / "config.json")
    checkpoint = Path(json.loads((run_dir / "metrics.json").read_text())["checkpoint"])
    torch.manual_seed(cfg.seed)
    agent_type = SampledPolicyAgent if sampled else PolicyAgent
    inputs = load_inputs(cfg, root)
    return evaluate_in_process(cfg, inputs, checkpoint, root, episodes=episodes, agent_type=agent_type).episodes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="finished run names under <data_root>/runs/")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--data-root", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    root = data_root(args.data_root)
    rows = []
    for name in args.runs:
        run_dir = run_path(root, name)
        for sampled in (False, True):
            episodes = play(run_dir, root, args.episodes, sampled)
            rows.append([name, "sampled" if sampled else "greedy", *summary(episodes)])
    head = ["run", "actions", "SPL", "success", "collisions", f"stuck (500 steps, < {STUCK_PATH_M:g} m)"]
    print(f"first {args.episodes} test episodes of each run's own test file, rendered")
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
