"""``benchmark episodes make|import``: sample PointNav episodes for a scene, or import a Habitat pointnav_v1 file."""

from __future__ import annotations

import argparse
from pathlib import Path

from astarnav_core.paths import check_name
from benchmark.commands.options import action_parser, add_verb
from benchmark.validate import positive_int
from leaderboard.protection import check_not_benchmark_file
from scene_import import SceneBundle
from tasks.episodes import (
    MAX_EPISODES,
    SPLITS,
    check_episode_count,
    default_episodes_path,
    import_episodes,
    make_episodes,
    save_episodes,
)
from tasks.errors import TaskError
from tasks.snap import SNAP_TOLERANCE


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = add_verb(sub, common, "episodes", "make PointNav episode files", None)
    late = action_parser()  # --data-root before or after the action word
    verbs = parser.add_subparsers(dest="episodes_verb", metavar="ACTION", required=True)
    make = verbs.add_parser("make", parents=[late], help="sample start/goal episodes for a scene")
    make.add_argument("--scene", required=True, help="scene bundle name")
    make.add_argument("--split", choices=SPLITS, default="train", help="episode split (default: train)")
    make.add_argument("-n", "--num", type=positive_int, default=500, help="number of episodes (default: 500)")
    make.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    make.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="output .json or .json.gz (default: <scene>/episodes/<split>.json.gz)",
    )
    make.add_argument(
        "--overwrite", action="store_true", help="replace an existing file (never a benchmark's pinned held-out file)"
    )
    add_max_episodes(make)
    make.set_defaults(func=make_command)
    imp = verbs.add_parser("import", parents=[late], help="check a Habitat pointnav_v1 file against a scene")
    imp.add_argument("file", help="Habitat pointnav_v1 .json or .json.gz (y-up positions)")
    imp.add_argument("--scene", required=True, help="scene bundle name")
    imp.add_argument("--split", choices=SPLITS, default="train", help="episode split (default: train)")
    imp.add_argument(
        "--snap-tolerance",
        type=float,
        default=SNAP_TOLERANCE,
        metavar="M",
        help=f"a start or goal at most M meters off the navigable map snaps onto it (default {SNAP_TOLERANCE:g})",
    )
    imp.add_argument(
        "--out", default=None, metavar="FILE", help="output file (default: <scene>/episodes/<split>.json.gz)"
    )
    add_max_episodes(imp)
    imp.set_defaults(func=import_command)


def add_max_episodes(parser: argparse.ArgumentParser) -> None:
    """``--max-episodes N``: the cap on a file's episodes (a larger count is refused before any work)."""
    parser.add_argument(
        "--max-episodes",
        type=positive_int,
        default=MAX_EPISODES,
        metavar="N",
        help=f"refuse more than N episodes (default {MAX_EPISODES}; raise it for a larger file)",
    )


def output_path(args: argparse.Namespace, bundle: SceneBundle) -> Path:
    """``--out`` or the split's default file; the name must end in .json or .json.gz."""
    out = Path(args.out).expanduser() if args.out else default_episodes_path(bundle, args.split)
    if not (out.name.endswith(".json") or out.name.endswith(".json.gz")):
        raise TaskError(f"--out {out}: the file name must end in .json or .json.gz")
    check_not_benchmark_file(out, args.data_root)
    if out.exists() and not getattr(args, "overwrite", False):
        raise TaskError(f"{out} exists ({args.split} episodes): pass --overwrite to replace it, or --out NEW")
    return out


def make_command(args: argparse.Namespace) -> int:
    bundle = SceneBundle.load(check_name(args.scene), args.data_root)
    check_episode_count(args.num, args.max_episodes)
    out = output_path(args, bundle)
    episodes = make_episodes(bundle, args.split, args.num, args.seed, progress=True)
    print(save_episodes(out, episodes))
    return 0


def import_command(args: argparse.Namespace) -> int:
    bundle = SceneBundle.load(check_name(args.scene), args.data_root)
    out = output_path(args, bundle)
    episodes, report = import_episodes(args.file, bundle, args.snap_tolerance, args.max_episodes, progress=True)
    print(report.summary())
    print(save_episodes(out, episodes))
    return 0
