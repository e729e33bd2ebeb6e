"""Poses when there are none: pycolmap SfM against open3d RGB-D odometry on a walk-through with its poses withheld.

    .venv/bin/python bench/pose_estimation.py [--frames 120] [--resolution 128] [--step 0.15]

Builds a Gibson-scale procedural home, renders a walk along A* paths through three far-apart points (frames
``--step`` m apart, heading along the path, 15 deg down), reads it back as a folder without poses and estimates
them with each method. Prints a table: ATE RMSE after a rigid alignment (SfM's scale comes from the depth
frames, not from the alignment) and the fused twin's free-cell agreement with the original navmap over the
cells the walk observed; the ``truth`` row fuses with the true poses (the agreement's ceiling).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from rich.table import Table

from benchmark.console import console
from benchmark.machine import cpu_model
from scene_import.gibson_homes import build_gibson_bundle
from scene_import.pose_accuracy import score_method
from scene_import.pose_estimation import METHODS, read_unposed_frames
from scene_import.walkthrough import write_walkthrough


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="gibson-quantico", help="Gibson-scale family of the home")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rooms", type=int, default=3, help="rooms of the home (fewer: a smaller home)")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--resolution", type=int, default=128, help="frame width and height in pixels")
    ap.add_argument("--step", type=float, default=0.15, help="meters walked between frames")
    ap.add_argument("--methods", default=",".join(METHODS + ("truth",)))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="astarnav-pose-bench-") as tmp:
        home = build_gibson_bundle(args.family, args.seed, data_root=Path(tmp), rooms=args.rooms)
        walk = Path(tmp) / "walk"
        res = args.resolution
        truth = write_walkthrough(home, walk, args.frames, res, res, args.step)
        frames = read_unposed_frames(walk)
        scores = [score_method(home, frames, truth, m) for m in args.methods.split(",")]
    path = np.linalg.norm(np.diff([-t[:3, :3].T @ t[:3, 3] for t in truth], axis=0), axis=1).sum()
    table = Table(title=f"{home.name} ({args.rooms} rooms): {len(frames)} frames of {res}x{res} px, {path:.1f} m walk")
    for col in ("method", "frames", "registered", "ATE RMSE cm", "agreement %", "seconds", "CPU"):
        table.add_column(col)
    for s in scores:
        row = (s.method, s.frames, s.registered, f"{100 * s.ate_rmse:.1f}", f"{100 * s.agreement:.1f}")
        table.add_row(*map(str, row), f"{s.seconds:.0f}", cpu_model())
    console().print(table)


if __name__ == "__main__":
    main()
