"""``benchmark study NAME``: train and test every (curriculum, seed), then compare them with the paper."""

from __future__ import annotations

import argparse
import os
import signal
from pathlib import Path

from astarnav_core.errors import AstarNavError
from benchmark.presets import EXPERIMENT_PRESETS
from benchmark.validate import positive_int

from .options import add_verb


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = add_verb(
        sub,
        common,
        "study",
        "compare curricula over seeds (the paper's table)",
        "Every (curriculum, seed) is an ordinary `benchmark run`, evaluated on the "
        "benchmark's held-out episodes and submitted to the leaderboard. A killed "
        "study resumes where it stopped; finished runs are reused. Writes "
        "<data_root>/studies/NAME/{results.csv,table.md,curves.png,paths.png,"
        "index.html}.",
    )
    p.add_argument("name", help="study name (its folder under <data_root>/studies/)")
    p.add_argument(
        "--curricula", default=None, metavar="LIST", help="comma-separated curricula (default pointnav,wp4,swp10,fwp)"
    )
    p.add_argument(
        "--seeds",
        default=None,
        metavar="N|LIST",
        help="a count (3: seeds 0,1,2; the default) or a comma-separated list of seeds",
    )
    p.add_argument(
        "--scene",
        default=None,
        help="the training home; its built-in benchmark tests the grid (default quantico-0: pointnav-quantico-v1; "
        "gibson-quantico-0: pointnav-quantico-v2)",
    )
    p.add_argument(
        "--homes",
        default=None,
        metavar="LIST",
        help="training-home counts, a grid for each: 1,4,16 trains in the first 1, 4 and 16 homes of --scene's "
        "family from its seed on (give --benchmark to test them on homes they never saw)",
    )
    p.add_argument(
        "--scenes",
        default=None,
        metavar="FAMILY:A-B",
        help="one set of training homes, seeds A..B of a family (the same as --scene FAMILY-A --homes B-A+1)",
    )
    p.add_argument(
        "--benchmark",
        default=None,
        metavar="NAME",
        help="test and rank every run on this benchmark, e.g. pointnav-unseen-v1 (default: the scene's own)",
    )
    p.add_argument(
        "--lattice-spacing",
        type=float,
        default=None,
        metavar="M",
        help="every run's latent-cache lattice spacing in metres (default: the preset's)",
    )
    p.add_argument(
        "--curriculum-scale",
        type=float,
        default=None,
        metavar="X",
        help="every run's curriculum scale (see `benchmark run --curriculum-scale`; default: the preset's)",
    )
    p.add_argument("--preset", default=None, choices=sorted(EXPERIMENT_PRESETS), help="experiment size (default cpu)")
    p.add_argument(
        "--inputs",
        default=None,
        metavar="PROFILE",
        help="every run's agent inputs: default or paper (see `benchmark run --inputs`; default default)",
    )
    p.add_argument(
        "--budget", type=positive_int, default=None, metavar="STEPS", help="env steps per run (default: the preset's)"
    )
    p.add_argument(
        "--jobs",
        type=positive_int,
        default=1,
        metavar="N",
        help="runs trained at once, each its own process (default 1; each cached run uses one core)",
    )
    p.add_argument(
        "--transfer",
        action="store_const",
        const=True,
        default=None,
        help="also TL-SWP: fine-tune the best swp10 run on the other home of the scene's benchmark "
        "(quantico-0: pleasant-0; gibson-quantico-0: gibson-pleasant-0), against swp10 and plain pointnav "
        "from scratch there at the same budget (all tested on that home's benchmark)",
    )
    p.add_argument(
        "--device",
        default="cpu",
        choices=("cpu", "cuda"),
        help="where each run's PPO trains: cpu (default) or cuda (each run on the least busy GPU)",
    )
    p.add_argument(
        "--archive",
        default=None,
        metavar="DIR",
        help="keep the finished runs (results, leaderboard entries, VAEs) and the report in DIR, e.g. in git, "
        "and continue from it on another machine: what DIR holds is restored first (its settings too)",
    )
    p.add_argument(
        "--reuse",
        action="append",
        default=[],
        metavar="DATA_ROOT",
        help="another data root whose finished runs train what a cell trains (tested on another benchmark): the "
        "cell reuses their training and only evaluates, and waits for one being trained (repeatable; the "
        "study's own data root is always looked in)",
    )
    p.add_argument(
        "--report",
        action="store_true",
        help="only rewrite the table and figures from finished runs (with --archive: its runs, scenes and "
        "board entries are restored into the data root first, so give --data-root a scratch folder for a "
        "report alone)",
    )
    p.set_defaults(func=handle)


def reuse_root(text: str) -> Path:
    """A ``--reuse`` data root: one that holds runs."""
    from astarnav_core.paths import data_root
    from benchmark.rundir import runs_dir

    root = data_root(text)
    if not runs_dir(root).is_dir():
        raise AstarNavError(f"--reuse {text}: {root} is not a data root with runs (no {runs_dir(root)})")
    return root


def stop_on_sigterm() -> None:
    """SIGTERM (a scheduler's or a session's end) stops the study as Ctrl-C does: its runs are stopped and the
    archive keeps their progress, instead of the study dying with nothing kept."""

    def interrupt(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)


def handle(args: argparse.Namespace) -> int:
    from astarnav_core.paths import data_root
    from benchmark.study import resolve_spec, run_study, write_all
    from benchmark.study.archive import adopt_archived_spec, open_archive, restore, save_report

    root = data_root(args.data_root)
    archive = None
    if args.archive is not None:
        archive = open_archive(args.archive)
        adopt_archived_spec(archive, args.name, root)
    spec = resolve_spec(
        args.name,
        root,
        args.curricula,
        args.seeds,
        args.preset,
        args.budget,
        args.transfer,
        inputs=args.inputs,
        scene=args.scene,
        homes=args.homes,
        benchmark=args.benchmark,
        lattice_spacing=args.lattice_spacing,
        curriculum_scale=args.curriculum_scale,
        scenes=args.scenes,
    )
    if archive is not None:
        archive = open_archive(archive, spec)
    if args.report:
        if archive is not None:  # a report of the archived runs, never an empty one over the archive's
            for line in restore(archive, spec, root):
                print(line)
        files = write_all(spec, root)
        if archive is not None:
            save_report(archive, spec, root)
    else:
        if args.jobs > (os.cpu_count() or 1):
            print(f"warning: --jobs {args.jobs} is more than this machine's {os.cpu_count()} cores")
        reuse = [reuse_root(r) for r in args.reuse]
        stop_on_sigterm()
        files = run_study(spec, root, args.jobs, device=args.device, archive=archive, reuse=reuse)["files"]
    print((files["table"]).read_text())
    for key in ("results", "curves", "paths", "homes", "html"):
        if key in files:
            print(f"{key}: {files[key]}")
    return 0
