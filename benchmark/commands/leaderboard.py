"""``benchmark leaderboard``: the ranked table (SPL, success, SoftSPL with 95% CIs) or a static HTML site."""

from __future__ import annotations

import argparse
from pathlib import Path

from astarnav_core.errors import AstarNavError
from astarnav_core.paths import data_root
from benchmark.console import console as make_console
from benchmark.record import record_baselines
from benchmark.validate import positive_int
from leaderboard import Store, build_site, get_benchmark, leaderboard, rich_table
from leaderboard.custom import TEST_EPISODES, add_benchmark
from leaderboard.headroom import headroom
from leaderboard.pending import record_pending
from leaderboard.ranking import entry_groups
from leaderboard.store import default_db_path
from tasks.episodes import MAX_EPISODES

from .options import action_parser, add_db_option, add_verb


def handler(args: argparse.Namespace) -> int:
    if args.benchmark:
        get_benchmark(args.benchmark, args.data_root)  # an unknown name is an error, not an empty table
    path = Path(args.db) if args.db else default_db_path(args.data_root)
    for line in record_pending(args.data_root, args.db):  # results a submit kept while the db was locked
        print(line)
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
            if bench != "-":
                console.print(headroom(entries, bench).line())
        if args.failures:
            for f in store.failures(args.benchmark):
                console.print(f"[red]failed[/red] {f['created']} {f['name']} on {f['benchmark']}: {f['reason']}")
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = add_verb(sub, common, "leaderboard", "show the ranked leaderboard or write it as HTML", __doc__)
    p.add_argument("--benchmark", default=None, metavar="NAME", help="one benchmark (default: all)")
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
    register_add(p)


def add_handler(args: argparse.Namespace) -> int:
    bench = add_benchmark(
        args.name, args.scene, args.episodes, args.seed, args.data_root, args.db, max_episodes=args.max_episodes
    )
    print(
        f"benchmark {bench.name}: scene {bench.scene}, {bench.n_episodes} test episodes (seed {bench.episode_seed}), "
        f"episode file sha256 {bench.episodes_sha256[:16]}... -> {bench.episodes_path(args.data_root)}"
    )
    print(f"submit to it with `benchmark submit RUN --name NAME --benchmark {bench.name}`")
    return 0


def baselines_handler(args: argparse.Namespace) -> int:
    """Prepare a benchmark (its scenes and episode files, pinned) and rank the random and A* oracle baselines."""
    if not args.benchmark:
        raise AstarNavError("benchmark leaderboard baselines: name the benchmark with --benchmark NAME")
    bench = get_benchmark(args.benchmark, args.data_root)
    for line in record_baselines(bench.name, data_root(args.data_root), args.episodes, args.sensor):
        print(f"baseline {line}")
    return 0


def register_baselines(verbs: argparse._SubParsersAction) -> None:
    """``benchmark leaderboard baselines --benchmark NAME [--episodes N]``."""
    p = verbs.add_parser(
        "baselines",
        parents=[action_parser()],
        help="prepare a benchmark and rank its random and A* oracle baselines",
        description=baselines_handler.__doc__,
    )
    p.add_argument("--benchmark", default=argparse.SUPPRESS, metavar="NAME", help="the benchmark")
    p.add_argument(
        "--episodes", type=positive_int, default=None, metavar="N", help="only its first N episodes (default all)"
    )
    p.add_argument("--sensor", type=positive_int, default=64, metavar="PX", help="their sensor size (default 64)")
    p.set_defaults(func=baselines_handler)


def register_add(p: argparse.ArgumentParser) -> None:
    """``benchmark leaderboard add NAME --scene SCENE [--episodes N --seed S]`` and ``benchmark leaderboard
    baselines``."""
    verbs = p.add_subparsers(dest="leaderboard_verb", metavar="ACTION")
    register_baselines(verbs)
    # options the parent parser also has: SUPPRESS keeps a value given before ``add`` from being reset
    add = verbs.add_parser(
        "add",
        parents=[action_parser()],
        help="make a benchmark on a scene (e.g. an imported mesh)",
        description=add_benchmark.__doc__,
    )
    add.add_argument("name", help="benchmark name (letters, digits, '_', '-', '.')")
    add.add_argument("--scene", required=True, help="scene bundle name (see `benchmark scenes list`)")
    add.add_argument(
        "--episodes", type=int, default=TEST_EPISODES, metavar="N", help=f"test episodes (default {TEST_EPISODES})"
    )
    add.add_argument("--seed", type=int, default=0, help="episode sampling seed (default 0)")
    add.add_argument(
        "--max-episodes",
        type=positive_int,
        default=MAX_EPISODES,
        metavar="N",
        help=f"refuse more than N test episodes (default {MAX_EPISODES}; raise it for a larger benchmark)",
    )
    add_db_option(add, late=True)
    add.set_defaults(func=add_handler)
