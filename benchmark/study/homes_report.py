"""A homes study's results (``--homes``): for each number of training homes and curriculum, SPL on the
benchmark's homes (never trained in) and on the run's own training homes; paired tests within a home count and
against the same curriculum trained in one home; and the figure of SPL against the number of training homes."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.perception.checkpoint import read_vae_info
from agents.perception.errors import CheckpointError
from agents.policy.plots import plt, save_figure

from .report import PRIMARY, RunResult, episode_means
from .spec import BASELINE_CURRICULUM, TRANSFER_CURRICULUM, StudySpec
from .stats import EFFICIENCY_WINDOW, MeanCI, Paired, episodes_to_success, paired_difference, t_interval

HOMES_HEAD = (
    "training homes",
    "curriculum",
    "seeds",
    "SPL, test homes",
    "success, test homes",
    "SPL, training homes",
    "vs PointNav, same homes (paired)",
    "verdict",
    "vs 1 home, same curriculum (paired)",
    "verdict",
)


def training_homes_mean(run: RunResult, metric: str = PRIMARY.name) -> float | None:
    """The run's ``metric`` over its training homes' test episodes (each home's mean, weighted by its episodes)."""
    homes = run.metrics.get("test_homes") or {}
    pairs = [(h.get(metric), h.get("episodes", 0)) for h in homes.values()]
    pairs = [(v, n) for v, n in pairs if v is not None and n]
    if not pairs:
        return None
    return float(sum(v * n for v, n in pairs) / sum(n for _, n in pairs))


@dataclass(frozen=True)
class HomesPoint:
    """One (curriculum, home count): mean ± CI across seeds on the test homes and on the training homes."""

    curriculum: str
    homes: int
    test: MeanCI
    training: MeanCI
    success: MeanCI


def grid_results(spec: StudySpec, results: Sequence[RunResult]) -> list[RunResult]:
    """The finished runs of the grid (not the transfer's)."""
    grid = set(spec.cells())
    return [r for r in results if r.cell in grid]


def group(results: Sequence[RunResult]) -> dict[tuple[int, str], list[RunResult]]:
    """Finished grid runs by (home count, curriculum), in grid order."""
    out: dict[tuple[int, str], list[RunResult]] = {}
    for r in results:
        out.setdefault((r.cell.homes, r.cell.curriculum), []).append(r)
    return out


def homes_point(n: int, cur: str, runs: Sequence[RunResult]) -> HomesPoint:
    """The seeds' mean ± CI of one (home count, curriculum) (``-`` where no run finished)."""
    return HomesPoint(
        cur,
        n,
        t_interval([r.test.get(PRIMARY.name) for r in runs]),
        t_interval([training_homes_mean(r) for r in runs]),
        t_interval([r.test.get("success") for r in runs]),
    )


def homes_points(results: Sequence[RunResult]) -> list[HomesPoint]:
    return [homes_point(n, cur, runs) for (n, cur), runs in group(results).items()]


def _paired(mine: list[RunResult], ref: list[RunResult]) -> Paired | None:
    a, b = episode_means(mine, PRIMARY.name), episode_means(ref, PRIMARY.name)
    return paired_difference(a, b) if a is not None and b is not None and len(a) == len(b) else None


def homes_rows(spec: StudySpec, results: Sequence[RunResult]) -> list[list[str]]:
    """One row per (home count, curriculum) of the grid, finished or not."""
    by = group(grid_results(spec, results))
    rows = []
    for n in spec.homes:
        for cur in spec.curricula:
            runs = by.get((n, cur), [])
            point = homes_point(n, cur, runs)
            within = None if cur == BASELINE_CURRICULUM else _paired(runs, by.get((n, BASELINE_CURRICULUM), []))
            one = None if n == min(spec.homes) else _paired(runs, by.get((min(spec.homes), cur), []))
            rows.append(
                [
                    str(n),
                    cur,
                    f"{len(runs)}/{len(spec.seeds)}",
                    str(point.test),
                    str(point.success),
                    str(point.training),
                    "reference" if cur == BASELINE_CURRICULUM else (str(within) if within else "-"),
                    within.verdict("PointNav") if within else "-",
                    "reference" if n == min(spec.homes) else (str(one) if one else "-"),
                    one.verdict(f"{min(spec.homes)} home") if one else "-",
                ]
            )
    return rows


def plot_homes(
    points: Sequence[HomesPoint],
    path: Path,
    title: str = "",
    counts: Sequence[int] = (),
    oracle: float | None = None,
) -> Path:
    """SPL against the number of training homes, one colour per curriculum: solid on the test homes (never
    trained in), dashed on the training homes; bars: 95% t interval across seeds. The x axis shows ``counts``
    (the study's home counts, finished or not); the curricula sit a little apart so their bars stay apart.
    ``oracle``: the A* oracle's SPL on the test homes, a grey line (the ceiling)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    if oracle is not None:
        ax.axhline(oracle, color="0.5", linestyle=":", label=f"A* oracle, test homes ({oracle:.3f})")
    curricula = list(dict.fromkeys(p.curriculum for p in points))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, cur in enumerate(curricula):
        mine = sorted((p for p in points if p.curriculum == cur), key=lambda p: p.homes)
        dodge = 2.0 ** (0.08 * (k - (len(curricula) - 1) / 2))
        x = np.asarray([p.homes for p in mine], dtype=float) * dodge
        for attr, style, where in (("test", "-", "test homes"), ("training", "--", "training homes")):
            cis = [getattr(p, attr) for p in mine]
            y = np.asarray([c.mean for c in cis])
            err = np.nan_to_num(np.asarray([c.half for c in cis]))
            ax.errorbar(
                x, y, yerr=err, fmt="o" + style, color=colors[k % len(colors)], capsize=3, label=f"{cur}, {where}"
            )
    if not points:
        ax.text(0.5, 0.5, "no finished run yet", ha="center", va="center", transform=ax.transAxes)
    ax.set_xscale("log", base=2)
    ticks = sorted(set(counts) | {p.homes for p in points})
    if ticks:
        ax.set_xticks(ticks, [str(t) for t in ticks])
        ax.minorticks_off()
        ax.set_xlim(ticks[0] / 1.6, ticks[-1] * 1.6)
    ax.set_xlabel("training homes")
    ax.set_ylabel(f"test {PRIMARY.label}")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if points:
        ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title + "  (solid: homes never trained in; dashed: the training homes)", fontsize=9)
    save_figure(fig, path)
    return Path(path)


TRANSFER_HEAD = (
    "run",
    "starts from",
    "SPL",
    "success",
    "vs scratch (paired)",
    "verdict",
    "training episodes to scratch's final SPL",
    "its VAE's held-out error, rgb / depth (the mean image's)",
)


def final_level(run: RunResult, window: int = EFFICIENCY_WINDOW) -> float | None:
    """A run's training SPL at its end: the mean over its last ``window`` final-goal episodes."""
    h = run.history
    if not h or not h.get("spl") or run.final_stage is None:
        return None
    final = np.asarray(h["stage"]) == run.final_stage
    spl = np.asarray(h["spl"], dtype=np.float64)[final]
    return float(spl[-window:].mean()) if len(spl) >= window else None


def episodes_to_level(run: RunResult, level: float | None) -> int | None:
    """Training episodes until ``run``'s running SPL on final-goal episodes first reaches ``level``."""
    h = run.history
    if level is None or not h or not h.get("spl") or run.final_stage is None:
        return None
    return episodes_to_success(h["episode"], h["spl"], h["stage"], run.final_stage, threshold=level)


def vae_errors(run: RunResult) -> str:
    """The held-out rgb / depth errors of the VAE whose latents the run's policy reads, beside those of the
    views' mean image (a part no better than it carries little); '-' when the run's VAE is not at hand."""
    try:
        vae = json.loads((Path(run.run_dir) / "config.json").read_text())["vae"]
        held = read_vae_info(vae)["held_out"]
        errors = [held[f"{part}_mse"] for part in ("rgb", "depth")]
        means = [held[f"{part}_mean_image_mse"] for part in ("rgb", "depth")]
    except (TypeError, OSError, KeyError, ValueError, CheckpointError):
        return "-"
    return "{:.4f} / {:.4f} ({:.4f} / {:.4f})".format(*errors, *means)


def first_full_window(run: RunResult, window: int = EFFICIENCY_WINDOW) -> int | None:
    """The training episode that completes ``run``'s first ``window`` final-goal episodes: the earliest answer
    ``episodes_to_level`` can give, which the curriculum's schedule sets (SWP-10 gives the goal alone from
    episode 20 000 at the cpu budget)."""
    h = run.history
    if not h or not h.get("stage") or run.final_stage is None:
        return None
    final = [e for e, s in zip(h["episode"], h["stage"], strict=True) if s == run.final_stage]
    return int(final[window - 1]) if len(final) >= window else None


def reached_text(run: RunResult, reached: int | None) -> str:
    """``episodes_to_level``'s answer for the table, saying when it is the first one the schedule allows."""
    if reached is None:
        return "not reached"
    if reached == first_full_window(run):
        return f"{reached:,} (at once: its first {EFFICIENCY_WINDOW} goal-alone episodes)"
    return f"{reached:,}"


def transfer_rows(spec: StudySpec, results: Sequence[RunResult]) -> list[list[str]]:
    """TL-SWP from each home count's best SWP-10 run, SWP-10 and plain PointNav from scratch, in the home none
    trained in; each paired with SWP-10 from scratch."""
    cells = spec.transfer_cells()
    by = {c.label: [r for r in results if r.cell == c] for c in cells}
    scratch = spec.transfer_reference()
    level = final_level(by[scratch][0]) if by[scratch] else None
    rows = []
    for cell in cells:
        runs = by[cell.label]
        paired = None if cell.label == scratch else _paired(runs, by[scratch])
        reached = episodes_to_level(runs[0], level) if runs else None
        rows.append(
            [
                cell.label,
                f"best {cell.init_from} run" if cell.init_from else "random policy",
                f"{runs[0].test[PRIMARY.name]:.3f}" if runs else "-",
                f"{runs[0].test.get('success', float('nan')):.3f}" if runs else "-",
                "reference" if cell.label == scratch else (str(paired) if paired else "-"),
                paired.verdict("scratch") if paired else "-",
                "-" if not runs or level is None else reached_text(runs[0], reached),
                vae_errors(runs[0]) if runs else "-",
            ]
        )
    return rows


def transfer_section(spec: StudySpec, results: Sequence[RunResult]) -> list[str]:
    """The transfer's paragraph and table (markdown)."""
    from .report import markdown_table, transfer_against_pointnav

    there = spec.transfer_cells()[-1].scene
    text = (
        f"Transfer to {there}, a home no run above trained in (its own test episodes): TL-SWP fine-tunes the "
        f"best {TRANSFER_CURRICULUM} run (by test SPL) of the smallest and of the largest home count; scratch "
        f"trains {TRANSFER_CURRICULUM} there from a random policy, scratch-pointnav plain PointNav; all at the same "
        "budget, seed "
        f"{spec.seeds[0]}. Training episodes to scratch's final SPL: the first training episode at which the "
        f"running SPL over {EFFICIENCY_WINDOW} final-goal episodes reaches scratch's over its last "
        f"{EFFICIENCY_WINDOW}. The runs read different VAEs (TL-SWP's fine-tuned from its source's, scratch's "
        "trained there), so the last column shows how much of the views each one's latents carry."
    )
    return [
        text,
        markdown_table(TRANSFER_HEAD, transfer_rows(spec, results)),
        *transfer_against_pointnav(spec, results),
        *transfer_between_counts(spec, results),
    ]


def transfer_between_counts(spec: StudySpec, results: Sequence[RunResult]) -> list[str]:
    """TL-SWP from the most training homes against TL-SWP from the fewest, on the same test episodes (does a
    policy of many homes transfer better than one of a single home?), when both finished."""
    tls = [c for c in spec.transfer_cells() if c.init_from]
    if len(tls) < 2:
        return []
    few, many = tls[0], tls[-1]
    paired = _paired([r for r in results if r.cell == many], [r for r in results if r.cell == few])
    return (
        [] if paired is None else [f"{many.label} against {few.label} (paired): {paired}, {paired.verdict(few.label)}."]
    )
