"""``benchmark leaderboard``: the ranked table (SPL, success, SoftSPL with 95% CIs) or a static HTML site."""

from __future__ import annotations

import argparse
from pathlib import Path

from benchmark.console import console as make_console
from leaderboard import Store, benchmark_names, build_site, leaderboard, rich_table
from leaderboard.ranking import entry_groups
from leaderboard.store import default_db_path

from .submit import add_db_option


def handler(args: argparse.Namespace) -> int:
    path = Path(args.db) if args.db else default_db_path(args.data_root)
    console = make_console()
    if not path.exists():
        console.print(f"no leaderboard yet at {path}: submit with `benchmark submit RUN --name NAME`")
        return 0
    with Store(path, readonly=args.html is None) as store:
        if args.html:
            index = build_site(store, args.html, args.benchmark, args.data_root)
            print(f"leaderboard site written to {index}")
            return 0
        entries = leaderboard(store, args.benchmark, method=args.ci, seed=args.seed)
        benches = [args.benchmark] if args.benchmark else sorted({e.benchmark for e in entries}) or ["-"]
        for bench in benches:
            for title, group in entry_groups([e for e in entries if e.benchmark == bench]) or [(bench, [])]:
                console.print(rich_table(group, title=title))
        if args.failures:
            for f in store.failures(args.benchmark):
                console.print(
                    f"[red]failed[/red] {f['created']} {f['name']} on {f['benchmark']}: {f['reason']}"
                )
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "leaderboard",
        parents=[common],
        help="show the ranked leaderboard or write it as HTML",
        description=__doc__,
    )
    p.add_argument(
        "--benchmark", default=None, choices=benchmark_names(), help="one benchmark (default: all)"
    )
    add_db_option(p)
    p.add_argument(
        "--html",
        default=None,
        metavar="DIR",
        help="write a static site (index.html + a page per entry) into DIR: a new or empty folder, or an earlier "
        "site (replaced); never a file, the data root or a folder of other files",
    )
    p.add_argument(
        "--ci",
        default="normal",
        choices=("normal", "bootstrap"),
        help="confidence interval: normal approximation or a seeded bootstrap",
    )
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    p.add_argument("--failures", action="store_true", help="also list failed evaluations")
    p.set_defaults(func=handler)
