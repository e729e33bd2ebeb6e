"""``benchmark eval RUN_OR_CHECKPOINT``: evaluate on a benchmark's test episodes, recording nothing."""

from __future__ import annotations

import argparse

from rich.table import Table

from astarnav_core.atomic import write_json
from benchmark.console import console
from benchmark.validate import new_output_file, positive_int
from leaderboard import LeaderboardError, confidence_interval, evaluate, load_submission, prepare_benchmark
from leaderboard.store import METRICS, Store
from leaderboard.video import check_video_dir, write_episode_videos
from scene_import import SceneBundle

from .options import add_eval_options, add_target_argument, add_verb, limits_from


def handler(args: argparse.Namespace) -> int:
    video_dir = check_video_dir(args.video) if args.video else None
    sub = load_submission(args.target, args.manifest)
    with Store.open(args.data_root, args.db) as store:
        prepared = prepare_benchmark(args.benchmark, store, args.data_root, record=False)  # pins nothing
    keep = {"keep_trajectories": args.episodes or prepared.n_episodes} if video_dir else {}
    result = evaluate(sub, prepared, limits_from(args, max_episodes=args.episodes, **keep), args.seed)
    if not result.ok:
        raise LeaderboardError(f"evaluation failed ({result.reason}): {result.detail.strip()}")
    table = Table(title=f"{args.target} on {args.benchmark}: {len(result.episodes)} episodes, {result.seconds:.0f} s")
    for col in ("metric", "mean", "95% CI"):
        table.add_column(col, justify="left" if col == "metric" else "right")
    for m in METRICS:
        est = confidence_interval([e[m] for e in result.episodes])
        table.add_row(m, f"{est.mean:.3f}", f"[{est.low:.3f}, {est.high:.3f}]")
    console().print(table)
    if args.json:
        write_json(
            args.json,
            {
                "benchmark": args.benchmark,
                "episodes_sha256": prepared.episodes_sha256,
                "checkpoint_sha256": sub.sha256,
                "episodes": result.episodes,
            },
        )
        print(f"per-episode results written to {args.json}")
    if video_dir:
        bundle = SceneBundle.load(prepared.bench.scene, args.data_root)
        for path in write_episode_videos(bundle, result.trajectories, video_dir):
            print(f"video: {path}")
    return 0


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = add_verb(sub, common, "eval", "evaluate a run or checkpoint on a benchmark (no recording)", __doc__)
    add_target_argument(p)
    add_eval_options(p)
    p.add_argument(
        "--episodes", type=positive_int, default=None, metavar="N", help="play only the first N test episodes"
    )
    p.add_argument(
        "--json", default=None, metavar="FILE", type=new_output_file, help="write per-episode results to FILE"
    )
    p.add_argument(
        "--video",
        default=None,
        metavar="DIR",
        help="write one MP4 per episode into DIR: RGB | depth | top-down map, with step, distance and action",
    )
    p.set_defaults(func=handler)
