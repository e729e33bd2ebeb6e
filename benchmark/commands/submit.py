"""``benchmark submit RUN_OR_CHECKPOINT --name NAME``: evaluate on a benchmark and record the result."""

from __future__ import annotations

import argparse

from leaderboard import submit

from .options import add_eval_options, add_target_argument, limits_from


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
