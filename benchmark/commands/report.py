"""``benchmark report``: write ``docs/results.md`` and its figures from the runs, the studies and the leaderboard."""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_verb


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = add_verb(
        sub,
        common,
        "report",
        "write docs/results.md and its figures from the runs, studies and leaderboard",
        "Reads every finished run's metrics.json and config.json, every study's results.csv and the "
        "leaderboard store under the data root (nothing is run or changed there), and writes a Markdown document: "
        "each table names the command that made its numbers and the machine (CPU model, GPU). Figures go to "
        "img/results/ beside it. Only a file this command wrote is replaced.",
    )
    p.add_argument("--out", type=Path, default=Path("docs/results.md"), metavar="FILE", help="default docs/results.md")
    p.add_argument(
        "--also",
        nargs="+",
        default=[],
        type=Path,
        metavar="DIR",
        help="more data roots to report on after --data-root's (e.g. a study kept in a data root of its own)",
    )
    p.add_argument(
        "--runs", nargs="+", default=None, metavar="RUN", help="these runs only (default: every finished run)"
    )
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from astarnav_core.paths import check_name, data_root, existing_dir
    from benchmark.results_doc import collect_all, write_report

    runs = [check_name(r, "run name") for r in args.runs] if args.runs else None
    roots = [data_root(args.data_root), *(existing_dir(d, "--also data root") for d in args.also)]
    sections = collect_all(roots, runs)
    out = write_report(sections, args.out)
    figures = sum(len(s.figures) for s in sections)
    print(f"wrote {out} ({len(sections)} tables, {figures} figures)")
    return 0
