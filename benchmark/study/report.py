"""A study's results from its runs' own files: ``results.csv``, ``table.md`` and ``index.html``.

Every number comes from a run's ``metrics.json`` (the leaderboard's evaluation of it on the benchmark's held-out
episodes) and ``history.csv`` (its training episodes); nothing is computed twice.
"""

from __future__ import annotations

import csv
import html
import io
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.policy.history import read_history
from astarnav_core.atomic import atomic_file
from astarnav_core.metric_spec import ranked_specs, shown_specs
from benchmark.rundir import run_path, run_seconds
from benchmark.schedule import short_of_final
from curricula import make_curriculum, waypoints_at_test
from scene_import.bundle import SceneBundle

from .spec import BASELINE_CURRICULUM, TRANSFER_CURRICULUM, Cell, StudySpec, scratch_label, study_dir, transfer_scene
from .stats import ALPHA, EFFICIENCY_THRESHOLD, MeanCI, Paired, episodes_to_success, paired_difference, t_interval

# The paper's 500-episode test results (SPL, success); WP-N row: its range over N, tested with waypoints.
PAPER = {
    "pointnav": ("0.73", "0.852"),
    "swp10": ("0.91", "0.96"),
    "fwp": ("0.77", "0.90"),
    "wp": ("0.85-0.92", ">= 0.98"),
    "tl-swp10": ("0.87", "0.95"),
}
SHOWN = shown_specs()  # the declared table metrics (astarnav_core.metric_spec): SPL, success, SoftSPL
METRICS = tuple(m.name for m in SHOWN)
PRIMARY = ranked_specs()[0]  # the first ranking key (SPL): best run, paired comparisons
CSV_FIELDS = (
    "curriculum",
    "seed",
    "homes",
    "run",
    "preset",
    "budget",
    "test_waypoints",
    *METRICS,
    "test_episodes",
    "train_steps",
    "train_episodes",
    "episodes_to_0.8",
    "wall_min",
)


@dataclass
class RunResult:
    """One finished run of the study, read from its folder."""

    cell: Cell
    run: str
    run_dir: Path
    metrics: dict[str, Any]
    history: dict[str, list[float]] = field(default_factory=dict)
    episodes_to: int | None = None
    final_stage: int | None = None  # the curriculum's last stage (final goal alone), when the history is read

    @property
    def curriculum(self) -> str:
        """The run's table row: the cell's label (its curriculum, or a transfer row of one)."""
        return self.cell.label

    @property
    def seed(self) -> int:
        return self.cell.seed

    @property
    def test(self) -> dict[str, float]:
        return self.metrics["test"]

    def per_episode(self, metric: str) -> list[float]:
        return [float(e[metric]) for e in self.metrics.get("test_episodes", [])]

    def csv_row(self, spec: StudySpec) -> list[Any]:
        m, train = self.test, self.metrics.get("train", {})
        return [
            self.curriculum,
            self.seed,
            self.cell.homes,
            self.run,
            spec.preset,
            spec.budget,
            waypoints_at_test(self.cell.curriculum),
            *(f"{m.get(k, float('nan')):.4f}" for k in METRICS),
            int(m.get("episodes", 0)),
            train.get("steps", ""),
            train.get("episodes", ""),
            "" if self.episodes_to is None else self.episodes_to,
            f"{run_seconds(self.run_dir, self.metrics) / 60:.1f}",
        ]


def collect(spec: StudySpec, root: Path) -> list[RunResult]:
    """The study's finished runs (``metrics.json`` written), grid then transfer, with their sample efficiency."""
    navmaps: dict[str, Any] = {}
    out = []
    for cell in spec.all_cells():
        name = spec.run_name(cell)
        run_dir = run_path(root, name)
        if not (run_dir / "metrics.json").is_file():
            continue
        res = RunResult(cell, name, run_dir, json.loads((run_dir / "metrics.json").read_text()))
        if (run_dir / "history.csv").is_file():
            if cell.scene not in navmaps:
                navmaps[cell.scene] = SceneBundle.load(cell.scene, root).navmap
            res.history = read_history(run_dir / "history.csv")
            res.final_stage = make_curriculum(cell.curriculum, navmaps[cell.scene]).final_stage()
            res.episodes_to = episodes_to_success(
                res.history["episode"], res.history["success"], res.history["stage"], res.final_stage
            )
        out.append(res)
    return out


def best_run(results: list[RunResult], label: str) -> RunResult | None:
    """The finished run of row ``label`` with the highest test SPL (the transfer's starting point)."""
    runs = [r for r in results if r.curriculum == label]
    return min(runs, key=lambda r: PRIMARY.sort_key(r.test.get(PRIMARY.name, 0.0))) if runs else None


def paper_numbers(label: str, curriculum: str) -> tuple[str, str]:
    """The paper's (SPL, success) for a table row (``label``: a curriculum, or a transfer row of one)."""
    if label in PAPER:
        return PAPER[label]
    return PAPER["wp"] if label == curriculum and waypoints_at_test(curriculum) else ("-", "-")


def comparisons(results: Sequence[RunResult], metric: str = PRIMARY.name) -> dict[str, Paired]:
    """Each curriculum against PointNav on the same test episodes (per-episode means over seeds)."""
    by = by_row(results)
    if BASELINE_CURRICULUM not in by:
        return {}
    ref = episode_means(by[BASELINE_CURRICULUM], metric)
    out = {}
    for cur, runs in by.items():
        mine = episode_means(runs, metric)
        if cur != BASELINE_CURRICULUM and mine is not None and ref is not None and len(mine) == len(ref):
            out[cur] = paired_difference(mine, ref)
    return out


def by_row(results: Sequence[RunResult]) -> dict[str, list[RunResult]]:
    """Results grouped by table row (curriculum label), in first-seen order."""
    by: dict[str, list[RunResult]] = {}
    for r in results:
        by.setdefault(r.curriculum, []).append(r)
    return by


def episode_means(runs: Sequence[RunResult], metric: str) -> np.ndarray | None:
    """Each test episode's ``metric``, averaged over the runs (None: no runs, or runs of different episodes)."""
    lists = [r.per_episode(metric) for r in runs]
    if not lists or len({len(x) for x in lists}) != 1 or not lists[0]:
        return None
    return np.mean(np.asarray(lists, dtype=np.float64), axis=0)


def table_head(against: str = "PointNav") -> tuple[str, ...]:
    """The grid's table head; ``against``: what the paired column compares with (the transfer's: scratch)."""
    return (
        "curriculum",
        "tested with",
        "seeds",
        *(m.label for m in SHOWN),
        f"train episodes to success {EFFICIENCY_THRESHOLD}",
        f"{PRIMARY.label} vs {against} (paired)",
        "verdict",
        "paper SPL",
        "paper success",
    )


TABLE_HEAD = table_head()


def table_rows(spec: StudySpec, results: Sequence[RunResult], transfer: bool = False) -> list[list[str]]:
    """One row per curriculum: mean ± 95% CI (t, across seeds), sample efficiency, paired test, the paper's.

    ``transfer``: the transfer rows instead (TL-SWP, paired against SWP-10 from scratch on the other home).
    """
    grid = [r for r in results if r.cell.scene == spec.scene]
    by = by_row(results)
    if transfer:
        reference, against = spec.transfer_reference(), "scratch"
        paired = transfer_comparison(by, [c.label for c in spec.transfer_cells()], reference)
    else:
        paired, reference, against = comparisons(grid), BASELINE_CURRICULUM, "PointNav"
    rows = []
    labels = [c.label for c in spec.transfer_cells()] if transfer else list(spec.curricula)
    curriculum_of = {c.label: c.curriculum for c in spec.all_cells()}
    n_seeds = 1 if transfer else len(spec.seeds)
    for cur in labels:
        runs = by.get(cur, [])
        est = {k: t_interval([r.test.get(k) for r in runs]) for k in METRICS}
        reached = [r.episodes_to for r in runs if r.episodes_to is not None]
        wp = waypoints_at_test(curriculum_of[cur])
        eff = "-" if not runs else f"{_int_ci(t_interval(reached))} ({len(reached)}/{len(runs)} reached)"
        if wp:
            eff = "n/a (never the goal alone)"
        p = paired.get(cur)
        rows.append(
            [
                cur,
                f"{wp} A* waypoints" if wp else "final goal",
                f"{len(runs)}/{n_seeds}",
                *(str(est[k]) for k in METRICS),
                eff,
                "reference" if cur == reference else (str(p) if p else "-"),
                "-" if p is None else p.verdict(against),
                *paper_numbers(cur, curriculum_of[cur]),
            ]
        )
    return rows


def transfer_comparison(by: dict[str, list[RunResult]], rows: Sequence[str], reference: str) -> dict[str, Paired]:
    """Each of ``rows`` (but ``reference``) against ``reference`` on the same test episodes of the other home, where
    both finished."""
    ref = episode_means(by.get(reference, []), PRIMARY.name)
    out = {}
    for row in rows:
        mine = episode_means(by.get(row, []), PRIMARY.name)
        if row != reference and mine is not None and ref is not None and len(mine) == len(ref):
            out[row] = paired_difference(mine, ref)
    return out


def transfer_against_pointnav(spec: StudySpec, results: Sequence[RunResult]) -> list[str]:
    """A line for each TL-SWP row against plain PointNav from scratch in the same home (when both finished): the
    comparison that a curriculum cut short by the budget does not flatter."""
    by = by_row(results)
    plain = scratch_label(BASELINE_CURRICULUM)
    tls = [c.label for c in spec.transfer_cells() if c.init_from]
    paired = transfer_comparison(by, [*tls, plain], plain)
    return [f"{tl} against {plain} (paired): {paired[tl]}, {paired[tl].verdict(plain)}." for tl in tls if tl in paired]


def _int_ci(ci: MeanCI) -> str:
    if ci.n == 0:
        return "-"
    return f"{ci.mean:,.0f}" if ci.n == 1 else f"{ci.mean:,.0f} ± {ci.half:,.0f}"


def unfinished_curricula(results: Sequence[RunResult]) -> list[str]:
    """The runs whose curriculum never reached its final stage (the goal alone) within the budget, each with the
    stage and episode count it ended at: their test asks for a task they never trained on."""
    out = []
    for r in results:
        cur = r.metrics.get("train", {}).get("curriculum") or {}
        if short_of_final(cur, r.final_stage):
            out.append(f"{r.run} (stage {cur['stage']} of {r.final_stage} after {cur.get('episodes', 0):,} episodes)")
    return out


def unfinished_note(results: Sequence[RunResult]) -> list[str]:
    """The report's paragraph on ``unfinished_curricula``, or nothing."""
    runs = unfinished_curricula(results)
    if not runs:
        return []
    return [
        "**Curriculum not finished:** "
        + "; ".join(runs)
        + ". The budget ended before these runs' schedule gave the final goal alone (episodes are longer in a "
        "larger home, so fewer fit in the budget), so they were tested on a task they never trained on."
    ]


def markdown_table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def describe(spec: StudySpec, results: Sequence[RunResult]) -> list[str]:
    """The study's settings and totals, one line each (the table's preamble)."""
    wall = sum(run_seconds(r.run_dir, r.metrics) for r in results) / 3600
    where = spec.scene
    if spec.homes:
        counts = ", ".join(map(str, spec.homes))
        where = f"{counts} training homes from {spec.scene} on (consecutive seeds of its family)"
    tested = f" Every run is tested and ranked on {spec.benchmark}." if spec.benchmark else ""
    spacing = f", latent-cache lattice {spec.lattice_spacing:g} m" if spec.lattice_spacing else ""
    spacing += f", curriculum scale {spec.curriculum_scale:g}" if spec.curriculum_scale else ""
    lines = [
        f"Study `{spec.name}`: task {spec.task} on {where}, preset {spec.preset}{spacing}, "
        f"budget {spec.budget:,} env steps per run, curricula {', '.join(spec.curricula)}, "
        f"seeds {', '.join(map(str, spec.seeds))}.{tested}",
        f"Finished runs: {len(results)} of {len(spec.cells()) + len(spec.transfer_cells())} "
        f"({wall:.1f} h of run time in all).",
        "Test: the benchmark's held-out episodes, rendered, greedy; mean ± 95% t interval across seeds. "
        "WP-N agents are tested with their N A* waypoints, as in the paper; all others with the final goal "
        "alone. Paired: per-episode SPL (mean over seeds) minus PointNav's on the same episodes, mean "
        "[bootstrap 95% CI], Wilcoxon signed-rank p; the verdict is beats / below only where the CI excludes 0 "
        f"and p < {ALPHA}. Sample efficiency: training episodes until the running "
        f"success over the last 200 final-goal-only training episodes first reaches {EFFICIENCY_THRESHOLD}.",
    ]
    if spec.homes:
        lines.append(
            "Test homes: the benchmark's, never trained in (every run is paired on the same episodes). Training "
            "homes: each run's own, on their test episodes (500 in all, spread evenly over the homes), so these "
            "are not paired across home counts. vs 1 home: per-episode SPL on the test homes minus that of the "
            "same curriculum trained in the first home alone."
        )
    return lines


def write_reports(spec: StudySpec, root: Path, results: Sequence[RunResult]) -> dict[str, Path]:
    """``results.csv``, ``table.md`` and ``index.html`` in the study folder (each written atomically)."""
    folder = study_dir(root, spec.name)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_FIELDS)
    writer.writerows(r.csv_row(spec) for r in results)
    head, rows = grid_table(spec, results)
    parts = ["\n".join(describe(spec, results)), markdown_table(head, rows)]
    if spec.transfer and spec.homes:
        from .homes_report import transfer_section

        parts += transfer_section(spec, results)
    elif spec.transfer:
        parts += [
            f"Transfer to {transfer_scene(spec.task, spec.scene)} (its benchmark's held-out episodes): "
            "TL-SWP fine-tunes the best "
            f"{TRANSFER_CURRICULUM} run above; scratch trains {TRANSFER_CURRICULUM} there from a random "
            f"policy, and {scratch_label(BASELINE_CURRICULUM)} plain PointNav, at the same budget; the paired column "
            f"compares each row with {spec.transfer_reference()} on the same episodes.",
            markdown_table(table_head("scratch"), table_rows(spec, results, transfer=True)),
            *transfer_against_pointnav(spec, results),
        ]
    parts += unfinished_note(results)
    md = "\n\n".join(parts) + "\n"
    out = {"results": folder / "results.csv", "table": folder / "table.md", "html": folder / "index.html"}
    for key, text in (("results", buf.getvalue()), ("table", md), ("html", study_page(spec, results, head, rows))):
        with atomic_file(out[key], "w") as fh:
            fh.write(text)
    return out


def grid_table(spec: StudySpec, results: Sequence[RunResult]) -> tuple[Sequence[str], list[list[str]]]:
    """The grid's table head and rows: by curriculum, against the paper's; with ``--homes``, by home count."""
    if spec.homes:
        from .homes_report import HOMES_HEAD, homes_rows

        return HOMES_HEAD, homes_rows(spec, results)
    return TABLE_HEAD, table_rows(spec, results)


def study_page(
    spec: StudySpec, results: Sequence[RunResult], head_row: Sequence[str], rows: Sequence[Sequence[str]]
) -> str:
    """The study's HTML page (linked from the leaderboard site): settings, table, curves and paths figures."""
    from leaderboard.site import html_page

    head = "".join(f"<th>{html.escape(h)}</th>" for h in head_row)
    body_rows = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    runs = "".join(
        f"<li>{html.escape(r.run)}: "
        + ", ".join(f"{m.label} {m.format(r.test.get(m.name, 0))}" for m in ranked_specs())
        + "</li>"
        for r in results
    )
    body = [
        f"<h1>Study {html.escape(spec.name)}</h1>",
        *(f"<p>{html.escape(line)}</p>" for line in describe(spec, results)),
        f"<table><thead><tr>{head}</tr></thead><tbody>{body_rows}</tbody></table>",
        '<h2>Training curves</h2><img src="curves.png" alt="training curves">',
        '<h2>Test paths</h2><img src="paths.png" alt="test paths">',
        *(
            ['<h2>SPL against training homes</h2><img src="homes.png" alt="SPL against training homes">']
            if spec.homes
            else []
        ),
        f"<h2>Runs</h2><ul>{runs}</ul>",
    ]
    return html_page(f"study {spec.name} - astar-nav-bench", "\n".join(body))
