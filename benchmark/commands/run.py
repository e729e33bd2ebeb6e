"""``benchmark run``: the main job (train with a curriculum, evaluate greedily, write a run folder)."""

from __future__ import annotations

import argparse

from benchmark.presets import EXPERIMENT_PRESETS, OBS_MODES
from benchmark.validate import positive_float, positive_int

from .options import add_verb


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = add_verb(
        sub,
        common,
        "run",
        "train PPO-LSTM with a curriculum and evaluate it",
        "Build or reuse the scene, episodes and VAE; train; evaluate on test episodes.",
    )
    # defaults (benchmark.run.RUN_DEFAULTS) are applied later, so that --resume can tell a given flag from none
    p.add_argument(
        "--task", default=None, help="pointnav (default) or pointnav_tl (fine-tune on the transfer scene from --init)"
    )
    p.add_argument("--curriculum", default=None, help="pointnav, wpN, swpN, fwp or adaptive (default swp10)")
    p.add_argument(
        "--env-id",
        default=None,
        metavar="ID",
        help="ManiSkill env id of a PointNav task (default PointNav-v1; plugins register more)",
    )
    p.add_argument("--preset", default=None, choices=sorted(EXPERIMENT_PRESETS), help="experiment size (default cpu)")
    p.add_argument(
        "--inputs",
        default=None,
        metavar="PROFILE",
        help="what the policy reads: default (the project's goal embedding, latents as the preset reads them) or "
        "paper (the paper's raw rho, phi and sampled z); docs/agent_inputs.md",
    )
    p.add_argument(
        "--budget",
        type=positive_int,
        default=None,
        metavar="STEPS",
        help="env steps, >= 1 (default: the preset's; with --resume: extend the run to this many)",
    )
    p.add_argument(
        "--minutes",
        type=positive_float,
        default=None,
        metavar="M",
        help="choose the budget (and scale the curriculum with it) so that the run's projected wall time on this "
        "machine, calibrated at start, fits M minutes; instead of --budget",
    )
    p.add_argument("--seed", type=int, default=None, help="seed, 0 <= SEED < 2**32 (default 0)")
    p.add_argument("--scene", default=None, help="scene name (default quantico-0, pleasant-0 for pointnav_tl)")
    p.add_argument(
        "--scenes",
        default=None,
        metavar="SPEC",
        help="train in several homes: FAMILY:A-B (seeds A..B, e.g. gibson-quantico:0-3) or NAME,NAME,...; one VAE on "
        "all their views, a latent cache per home, env i in home i mod H, tested in every home (instead of --scene)",
    )
    p.add_argument(
        "--lattice-spacing",
        type=positive_float,
        default=None,
        metavar="M",
        help="metres between latent-cache nodes (default: the preset's; a whole number of navmap cells)",
    )
    p.add_argument(
        "--curriculum-scale",
        type=positive_float,
        default=None,
        metavar="X",
        help="multiply the curriculum's episode boundaries by X (default: the preset's, 0.25 for cpu: SWP-10's goal "
        "alone from episode 20,000); lower it where episodes are longer than the preset's, e.g. in a larger home",
    )
    p.add_argument(
        "--benchmark",
        default=None,
        metavar="NAME",
        help="the leaderboard benchmark the trained policy is tested on and ranked in (default: its home's own, "
        "e.g. pointnav-unseen-v1 for homes never trained in); the training homes are tested too",
    )
    p.add_argument("--name", default=None, help="run folder name under <data_root>/runs/")
    p.add_argument("--init", default=None, metavar="RUN|CKPT", help="start from this policy (pointnav_tl)")
    p.add_argument("--resume", default=None, metavar="RUN", help="continue an existing run folder")
    p.add_argument(
        "--trained-by",
        default=None,
        metavar="RUN",
        help="reuse this finished run's training (a run folder, or a run name here): same settings and files but "
        "--name and --benchmark, checked; only the evaluation runs (e.g. its policy on another --benchmark)",
    )
    p.add_argument(
        "--obs",
        default=None,
        choices=OBS_MODES,
        help="training observations: cached (latent cache, no rendering) or rendered (SAPIEN cameras every "
        "step); default: whichever the calibration projects to finish sooner, latent-cache build included",
    )
    p.add_argument(
        "--rebuild-cache",
        action="store_true",
        help="rebuild the scene's latent cache even if one exists (e.g. after retraining the VAE)",
    )
    p.add_argument(
        "--rebuild",
        action="store_true",
        help="train the run's VAE again (a multi-home VAE on the run's homes) and rebuild its latent caches",
    )
    p.add_argument(
        "--nproc",
        type=positive_int,
        default=None,
        metavar="N",
        help="training processes on this machine, started through torchrun (default 1; with --resume: "
        "the run's own); at most the CPU cores (see --force), or the GPUs with --device cuda",
    )
    p.add_argument("--force", action="store_true", help="allow --nproc above the number of CPU cores")
    p.add_argument(
        "--device",
        default=None,
        choices=("cpu", "cuda"),
        help="where PPO trains: cpu (default) or cuda (each process on GPU LOCAL_RANK; NCCL between them)",
    )
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from benchmark import launch
    from benchmark.run import execute, plan_processes

    if not launch.in_job():  # this command, not a worker of a torchrun job
        nproc, name = plan_processes(args)
        if nproc > 1:
            return launch.launch(list(args.argv), nproc, name)
    metrics = execute(args)
    if "test" not in metrics:  # a rank other than 0: it trained, rank 0 reports
        return 0
    test = metrics["test"]
    secs = metrics["seconds"]["total"]
    print(
        f"test SPL {test.get('spl', 0.0):.3f}  success {test.get('success', 0.0):.3f}  "
        f"({int(test['episodes'])} test episodes; the run took {secs / 60:.1f} min)  run: {metrics['run_dir']}"
    )
    board = metrics.get("leaderboard")
    if board:
        print(
            f"leaderboard {board['benchmark']}: {board['status']} ({board['entries']} entries; "
            f"see `benchmark leaderboard --benchmark {board['benchmark']}`)"
        )
        for line in board.get("baselines", []):
            print(f"  baseline {line}")
    return 0
