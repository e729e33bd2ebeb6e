"""``benchmark submit RUN_OR_CHECKPOINT --name NAME``: evaluate on a benchmark and record the result."""

from __future__ import annotations

import argparse

from benchmark.validate import positive_float
from leaderboard import DEFAULT_BENCHMARK, EvalLimits, benchmark_names, submit


def add_db_option(p: argparse.ArgumentParser) -> None:
    """``--db FILE``: the leaderboard database."""
    p.add_argument(
        "--db",
        default=None,
        metavar="FILE",
        help="leaderboard database (default <data-root>/leaderboard.sqlite)",
    )


def add_target_argument(p: argparse.ArgumentParser) -> None:
    """The positional submission: a run folder, a checkpoint or a manifest."""
    p.add_argument(
        "target",
        metavar="RUN_OR_CHECKPOINT",
        help="a run folder (with manifest.json), a checkpoint (.pt/.safetensors) or a manifest .json",
    )


def add_eval_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``submit`` and ``eval``."""
    p.add_argument(
        "--benchmark",
        default=DEFAULT_BENCHMARK,
        metavar="NAME",
        help=f"benchmark to play (default {DEFAULT_BENCHMARK}; known: {', '.join(benchmark_names())}; "
        "`benchmark leaderboard add` makes more)",
    )
    p.add_argument(
        "--manifest",
        default=None,
        metavar="JSON",
        help="manifest of a bare checkpoint (default: X.json beside X.pt)",
    )
    add_db_option(p)
    p.add_argument(
        "--episode-timeout",
        type=positive_float,
        default=EvalLimits.episode_s,
        metavar="S",
        help="seconds one episode may take (default %(default)s)",
    )
    p.add_argument(
        "--timeout",
        type=positive_float,
        default=EvalLimits.total_s,
        metavar="S",
        help="seconds the whole evaluation may take (default %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0)")


def limits_from(args: argparse.Namespace, **kw) -> EvalLimits:
    return EvalLimits(episode_s=args.episode_timeout, total_s=args.timeout, **kw)


def handler(args: argparse.Namespace) -> int:
    outcome = submit(
        args.target,
        args.name,
        args.benchmark,
        args.data_root,
        args.db,
        args.manifest,
        limits_from(args),
        args.seed,
        args.videos,
    )
    print(outcome.message)
    if outcome.status == "failed":
        print(f"failure recorded (id {outcome.failure_id}); the leaderboard is unchanged")
        return 1
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "submit",
        parents=[common],
        help="evaluate a run or checkpoint and add it to the leaderboard",
        description=__doc__,
    )
    add_target_argument(p)
    p.add_argument("--name", required=True, help="entry name on the leaderboard (one checkpoint per name)")
    add_eval_options(p)
    p.add_argument(
        "--videos", type=int, default=1, metavar="K", help="MP4s of K test episodes for its site page (default 1)"
    )
    p.set_defaults(func=handler)
