"""``benchmark episodes make``: sample PointNav episodes for a scene into a Habitat pointnav_v1 file."""

from __future__ import annotations

import argparse
from pathlib import Path

from benchmark.validate import positive_int
from leaderboard.benchmarks import check_not_benchmark_file
from scene_import import SceneBundle
from scene_import.paths import check_name
from tasks.episodes import SPLITS, default_episodes_path, make_episodes, save_episodes
from tasks.errors import TaskError


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = sub.add_parser("episodes", parents=[common], help="make PointNav episode files")
    verbs = parser.add_subparsers(dest="episodes_verb", metavar="ACTION", required=True)
    make = verbs.add_parser("make", parents=[common], help="sample start/goal episodes for a scene")
    make.add_argument("--scene", required=True, help="scene bundle name")
    make.add_argument("--split", choices=SPLITS, default="train", help="episode split (default: train)")
    make.add_argument("-n", "--num", type=positive_int, default=500, help="number of episodes (default: 500)")
    make.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    make.add_argument("--out", default=None, metavar="FILE",
                      help="output .json or .json.gz (default: <scene>/episodes/<split>.json.gz)")
    make.add_argument("--overwrite", action="store_true",
                      help="replace an existing file (never a benchmark's pinned held-out file)")
    make.set_defaults(func=make_command)


def make_command(args: argparse.Namespace) -> int:
    bundle = SceneBundle.load(check_name(args.scene), args.data_root)
    out = Path(args.out).expanduser() if args.out else default_episodes_path(bundle, args.split)
    if not (out.name.endswith(".json") or out.name.endswith(".json.gz")):
        raise TaskError(f"--out {out}: the file name must end in .json or .json.gz")
    check_not_benchmark_file(out, args.data_root)
    if out.exists() and not args.overwrite:
        raise TaskError(f"{out} exists ({args.split} episodes): pass --overwrite to replace it, or --out NEW")
    episodes = make_episodes(bundle, args.split, args.num, args.seed, progress=True)
    print(save_episodes(out, episodes))
    return 0
