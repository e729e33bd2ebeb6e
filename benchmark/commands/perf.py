"""``benchmark perf``: one table of speed figures measured in one run (render, env, planner, encoder, training,
training with 1 and 2 processes)."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from pathlib import Path

from benchmark.validate import new_output_file

from .options import add_verb

# (section, module, function): each function returns rows {what, size, value, unit[, ratio, target]}
SECTIONS = (
    ("env", "tasks.perf", "env_perf_rows"),
    ("planner", "curricula.perf", "planner_perf_rows"),
    ("encoder", "agents.perception.perf", "encoder_perf_rows"),
    ("training", "agents.policy.perf", "training_perf_rows"),
    ("distributed", "agents.policy.dist_perf", "distributed_perf_rows"),
)


def register(sub: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    summary = "measure render, env, planner, encoder and training speed (1 and 2 processes)"
    p = add_verb(sub, common, "perf", summary, None)
    p.add_argument("--only", nargs="+", choices=[s[0] for s in SECTIONS], help="sections to run (default: all)")
    p.add_argument("--markdown", action="store_true", help="print a Markdown table (for the README)")
    p.add_argument(
        "--json",
        default=None,
        metavar="FILE",
        type=new_output_file,
        help="also write the rows as a JSON list (each with key, value, unit), atomically",
    )
    p.set_defaults(func=cmd_perf)


def section_fn(module: str, name: str) -> Callable[[], list[dict]]:
    return getattr(importlib.import_module(module), name)


def fmt(v: object, digits: int = 1) -> str:
    if v is None or v == "":
        return ""
    if isinstance(v, float):
        return f"{v:.{digits}f}" if abs(v) >= 0.1 else f"{v:.3g}"
    return str(v)


def cmd_perf(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    chosen = [s for s in SECTIONS if not args.only or s[0] in args.only]
    rows: list[tuple[str, dict]] = []
    for section, module, name in tqdm(chosen, desc="perf", unit="section"):
        for row in section_fn(module, name)():
            rows.append((section, row))
    if args.json:
        from astarnav_core.atomic import write_json

        write_json(Path(args.json).expanduser(), [{"section": s, **r} for s, r in rows])
    header = ["section", "what", "size", "value", "unit", "ratio", "target"]
    table = [
        [
            s,
            r["what"],
            r.get("size", ""),
            fmt(r["value"], 2 if r["unit"] == "x" else 1),
            r["unit"],
            fmt(r.get("ratio"), 2),
            r.get("target", ""),
        ]
        for s, r in rows
    ]
    if args.markdown:
        print("| " + " | ".join(header) + " |")
        print("|" + "---|" * len(header))
        for line in table:
            print("| " + " | ".join(line) + " |")
        return 0
    from rich.table import Table

    from benchmark.console import console

    t = Table(title="astar-nav-bench perf (one run, this machine)")
    for h in header:
        t.add_column(h, justify="right" if h in ("value", "ratio") else "left")
    for line in table:
        t.add_row(*line)
    console().print(t)
    return 0
