"""``benchmark submit RUN_OR_CHECKPOINT --name NAME``: evaluate on a benchmark and record the result.

Exit code 0: ranked (or already on the board); 1: not on the board (a recorded failure, or a finished evaluation
kept pending because the database was locked); 2: refused before anything was evaluated or recorded."""

from __future__ import annotations

import argparse

from benchmark.validate import non_negative_int
from leaderboard import submit
from leaderboard.pending import record_pending

from .options import add_eval_options, add_target_argument, add_verb, limits_from


def handler(args: argparse.Namespace) -> int:
    for line in record_pending(args.data_root, args.db):  # results an earlier submit kept while the db was locked
        print(line)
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
    return 1 if outcome.status == "pending" else 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = add_verb(sub, common, "submit", "evaluate a run or checkpoint and add it to the leaderboard", __doc__)
    add_target_argument(p)
    p.add_argument("--name", required=True, help="entry name on the leaderboard (one checkpoint per name)")
    add_eval_options(p)
    p.add_argument(
        "--videos",
        type=non_negative_int,
        default=1,
        metavar="K",
        help="MP4s of K test episodes for its site page (default 1)",
    )
    p.set_defaults(func=handler)
