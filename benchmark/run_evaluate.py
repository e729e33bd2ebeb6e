"""A trained run's evaluation: its manifest, then the leaderboard's own evaluation when the run counts for a
benchmark, else greedy test episodes in this process; the same saved policy either way. A multi-home run is
tested in every training home on that home's test episodes (the first home's through its benchmark, when it has
one); its result is every home's episodes together, each marked with its ``home``. A run given ``--benchmark``
elsewhere (homes it never trained in) reports that benchmark's evaluation as its test, and each training home's
test beside it. The in-process tests keep a journal each in the run's ``test_journals/`` until the evaluation is
done, so a run killed part way through one resumes it at its next episode."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from agents.evaluate import EvalResult, evaluate
from agents.policy import PolicyAgent
from agents.policy.inputs import get_input_profile
from astarnav_core.errors import AstarNavError
from benchmark.record import TRAJECTORIES, benchmark_for, record_run, write_manifest
from benchmark.run_config import RunConfig
from benchmark.run_inputs import HomeInputs, RunInputs, rendered_env
from benchmark.run_train import TrainResult
from curricula import make_curriculum, waypoints_at_test
from leaderboard.journal import EvalJournal
from scene_import.pins import sha256_file

TEST_JOURNALS = "test_journals"  # in the run folder: one journal per in-process test, removed once all are done


@dataclass(frozen=True)
class RunEvaluation:
    """The test episodes (and trajectories) of the run's policy, and its leaderboard entry (None: no benchmark)."""

    result: EvalResult
    board: dict[str, Any] | None
    homes: dict[str, EvalResult] = field(default_factory=dict)  # a multi-home run's, by home


def evaluate_in_process(
    cfg: RunConfig,
    inputs: RunInputs,
    checkpoint: Path,
    root: Path,
    home: HomeInputs | None = None,
    episodes: int | None = None,
    agent_type: type[PolicyAgent] = PolicyAgent,
    journals: Path | None = None,
) -> EvalResult:
    """Greedy episodes of the run's own test file (``home``'s, of a multi-home run), WP-N agents with their A*
    waypoints: the first ``episodes`` of it (default: the preset's test episodes). ``agent_type``: another way
    to play the saved policy (``bench/sampled_actions.py``'s sampled actions). ``journals``: the folder of the
    test's journal (``<home>.jsonl``), from which a killed test resumes."""
    preset = cfg.preset
    bundle, test_path = (home.bundle, home.test_path) if home is not None else (inputs.bundle, inputs.test_path)
    waypoints = waypoints_at_test(cfg.curriculum)
    goals = make_curriculum(f"wp{waypoints}", bundle.navmap) if waypoints else None
    eval_env = rendered_env(
        preset, bundle, test_path, "test", cfg.env_id, preset.eval_envs, root, cfg.seed, goals, False
    )
    n_test = min(episodes or preset.test_episodes, len(eval_env.episodes))
    # the saved policy, read as the leaderboard reads it: the same agent whichever evaluates it
    agent = agent_type.from_checkpoint(checkpoint, inputs.encoder)
    journal = None
    if journals is not None:
        key = {"checkpoint_sha256": sha256_file(checkpoint), "test_sha256": sha256_file(test_path), "seed": cfg.seed}
        key |= {"episodes": n_test, "agent": agent_type.__name__, "waypoints": waypoints}
        journal = EvalJournal(journals / f"{bundle.name}.jsonl", key)
    desc = f"test {bundle.name}"
    result = evaluate(eval_env, agent, n_test, cfg.seed, desc=desc, keep_trajectories=TRAJECTORIES, journal=journal)
    eval_env.close()
    return result


def evaluate_run(run_dir: Path, cfg: RunConfig, inputs: RunInputs, trained: TrainResult, root: Path) -> RunEvaluation:
    """Write the manifest and evaluate the run (rank 0 alone, after training)."""
    torch.set_num_threads(1)  # evaluation renders: lavapipe needs the other core
    use_mu = get_input_profile(cfg.inputs).reads_mu(cfg.preset.policy_use_mu)
    write_manifest(run_dir, cfg, trained.checkpoint, inputs.vae_file, trained.steps, trained.wall_s, use_mu)
    # a run that counts for a leaderboard benchmark is evaluated by the leaderboard itself (its loop, its
    # episodes, in its sandboxed process): the run reports what the board ranks
    board = record_run(run_dir, cfg, root, cfg.preset.test_episodes)
    journals = run_dir / TEST_JOURNALS
    evaluation = played_tests(cfg, inputs, trained, root, board, journals)
    shutil.rmtree(journals, ignore_errors=True)  # every test is done: nothing left to resume
    return evaluation


def played_tests(
    cfg: RunConfig,
    inputs: RunInputs,
    trained: TrainResult,
    root: Path,
    board: dict[str, Any] | None,
    journals: Path,
) -> RunEvaluation:
    """The run's tests: the board's evaluation (``board``) where it has one, the rest in process."""
    first = None
    if board is not None and board.get("episodes"):
        first = EvalResult(episodes=board.pop("episodes"), trajectories=board.pop("trajectories"))
    if tested_elsewhere(cfg, root):
        if first is None:  # the board's evaluation is this run's test: without it there is none to report
            status = board.get("status") if board else "not submitted"
            raise AstarNavError(
                f"the evaluation on --benchmark {cfg.benchmark} gave no result ({status}); the run's checkpoints are "
                f"kept: submit it with `benchmark submit {cfg.name} --benchmark {cfg.benchmark}`"
            )
        homes = homes_tested(cfg, inputs, trained.checkpoint, root, spread=True, journals=journals)
        # the plot of test paths is drawn on the first training home's map, so it shows that home's paths
        shown = EvalResult(episodes=first.episodes, trajectories=next(iter(homes.values())).trajectories)
        return RunEvaluation(shown, board, homes)
    homes = homes_tested(cfg, inputs, trained.checkpoint, root, first, journals=journals)
    if not inputs.homes:  # one home: its test is the run's, with no per-home breakdown
        return RunEvaluation(next(iter(homes.values())), board)
    return RunEvaluation(pooled(homes), board, homes)


def tested_elsewhere(cfg: RunConfig, root: Path) -> bool:
    """Whether ``--benchmark`` names a benchmark other than the one the run's first home counts for."""
    return bool(cfg.benchmark) and cfg.benchmark != benchmark_for(cfg.task, cfg.scene, cfg.env_id, root)


def homes_tested(
    cfg: RunConfig,
    inputs: RunInputs,
    checkpoint: Path,
    root: Path,
    first: EvalResult | None = None,
    spread: bool = False,
    journals: Path | None = None,
) -> dict[str, EvalResult]:
    """Each training home's test on its own test episodes, by home (``first``: the first home's, already played
    by the leaderboard). ``spread`` (a run tested elsewhere, whose training homes are the second test): the
    preset's test episodes in all, spread evenly over the homes, so 16 homes cost what one does."""
    if not inputs.homes:
        return {inputs.bundle.name: first or evaluate_in_process(cfg, inputs, checkpoint, root, journals=journals)}
    each = -(-cfg.preset.test_episodes // len(inputs.homes)) if spread else None
    homes = {}
    for k, home in enumerate(inputs.homes):
        played = first if k == 0 else None
        homes[home.bundle.name] = played or evaluate_in_process(
            cfg, inputs, checkpoint, root, home, each, journals=journals
        )
    return homes


def pooled(homes: dict[str, EvalResult]) -> EvalResult:
    """Every home's test episodes in home order, each with its ``home``; the first home's trajectories."""
    episodes = [e | {"home": name} for name, r in homes.items() for e in r.episodes]
    return EvalResult(episodes=episodes, trajectories=next(iter(homes.values())).trajectories)
