"""Ranking: per-entry means with 95% confidence intervals over episodes, ordered by the ranked metrics of
``astarnav_core.metric_spec`` (SPL, then success); its table shows the declared table columns."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from astarnav_core.metric_spec import MetricSpec, ranked_specs, shown_specs, spec_of

from .store import METRICS, NOT_STORED

Z95 = 1.96
SHOWN = shown_specs()  # estimated for every entry and shown in its table, the ranked ones first
RANKED = ranked_specs()


@dataclass(frozen=True)
class Estimate:
    """A mean over episodes and its 95% confidence interval."""

    mean: float
    low: float
    high: float
    n: int

    @property
    def half_width(self) -> float:
        """Half the interval's width (unclipped intervals are symmetric about the mean)."""
        return max(self.mean - self.low, self.high - self.mean)

    def format(self, fmt: str = ".3f") -> str:
        return f"{self.mean:{fmt}} ± {self.half_width:{fmt}}"

    def __str__(self) -> str:
        return self.format()


def confidence_interval(
    values: Sequence[float],
    method: str = "normal",
    seed: int = 0,
    n_boot: int = 2000,
    bounds: tuple[float, float] | None = None,
) -> Estimate:
    """95% CI of the mean: ``normal`` (mean +- 1.96 std/sqrt(n)) or seeded percentile ``bootstrap``."""
    x = np.asarray(values, dtype=np.float64)
    n = int(x.size)
    if n == 0:
        raise ValueError("confidence_interval of no values")
    mean = float(x.mean())
    if n == 1:
        return Estimate(mean, mean, mean, 1)
    if method == "normal":
        half = Z95 * float(x.std(ddof=1)) / np.sqrt(n)
        low, high = mean - half, mean + half
        if bounds is not None:  # a metric in [0, 1] cannot have an interval outside it
            low, high = max(low, bounds[0]), min(high, bounds[1])
        return Estimate(mean, low, high, n)
    if method == "bootstrap":
        rng = np.random.default_rng(seed)
        means = x[rng.integers(0, n, size=(n_boot, n))].mean(axis=1)
        low, high = np.percentile(means, [2.5, 97.5])
        return Estimate(mean, float(low), float(high), n)
    raise ValueError(f"unknown confidence interval method {method!r}: use 'normal' or 'bootstrap'")


@dataclass
class Entry:
    """One ranked submission: its identity, manifest facts and metric estimates."""

    rank: int
    submission_id: int
    name: str
    benchmark: str
    checkpoint_sha256: str
    manifest: dict[str, Any]
    estimates: dict[str, Estimate] = field(default_factory=dict)
    created: str = ""
    full_episodes: int | None = None  # the benchmark's episode count; fewer: a partial entry, ranked apart
    plugin_estimates: dict[str, Estimate] = field(default_factory=dict)  # metrics of tasks.metric_plugins, unranked

    @property
    def partial(self) -> bool:
        """Played on the first ``episodes`` of the benchmark's file only: not comparable with full entries."""
        return self.full_episodes is not None and self.episodes < self.full_episodes

    @property
    def waypoints(self) -> int:
        """A* waypoints given at test time (WP-N agents): ranked apart from final-goal-only entries."""
        return int(self.manifest.get("eval_waypoints") or 0)

    @property
    def episodes(self) -> int:
        return self.estimates[RANKED[0].name].n

    @property
    def training_steps(self) -> int | None:
        return self.manifest.get("training_steps")

    @property
    def wall_time_s(self) -> float | None:
        return self.manifest.get("wall_time_s")

    @property
    def curriculum(self) -> str:
        return str(self.manifest.get("curriculum") or "-")

    @property
    def kind(self) -> str:
        return str(self.manifest.get("agent_kind", "-"))

    @property
    def inputs(self) -> str:
        """A policy's input profile (agents.policy.inputs; "default" for manifests that predate it), else "-"."""
        return str(self.manifest.get("inputs") or "default") if self.kind == "policy" else "-"

    @property
    def homes(self) -> list[str]:
        """The homes it trained in: the manifest's ``trained_on``; an older policy entry's recorded scene(s)."""
        extra = self.manifest.get("extra") or {}
        scene = [extra["scene"]] if isinstance(extra.get("scene"), str) else []
        return list(self.manifest.get("trained_on") or extra.get("scenes") or scene)

    @property
    def trained_on(self) -> str:
        """``homes`` named compactly (``gibson-quantico-0-3``), "-" for none (baselines)."""
        from scene_import.families import scenes_label

        return scenes_label(tuple(self.homes)) if self.homes else "-"


def plugin_metric_keys(rows: Sequence[dict[str, Any]]) -> set[str]:
    """The metrics that plugins recorded for every one of ``rows`` (beyond the store's own columns)."""
    keys = [set(r) - set(METRICS) - set(NOT_STORED) - {"episode_id"} for r in rows]
    return set.intersection(*keys) if keys else set()


def estimate(spec: MetricSpec, values: Sequence[float], method: str = "normal", seed: int = 0) -> Estimate:
    """A metric's aggregate over episodes as its declaration says (``mean``: the mean and its 95% CI)."""
    if spec.aggregate != "mean":
        raise ValueError(f"metric {spec.name!r}: unknown aggregate {spec.aggregate!r}")
    return confidence_interval(values, method, seed, bounds=spec.bounds)


def sort_key(e: Entry) -> tuple[float, ...]:
    """Better ranked means first, key by key; then submission order."""
    return (*(m.sort_key(e.estimates[m.name].mean) for m in RANKED), e.submission_id)


def ranking_rule() -> str:
    """``SPL, then success``: the ranked metrics' labels in order."""
    return ", then ".join(m.label for m in RANKED)


def rank_entries(
    submissions: Sequence[dict[str, Any]], episodes_of: Any, method: str = "normal", seed: int = 0
) -> list[Entry]:
    """Entries sorted by the ranked metrics' means (SPL, then success; better first), then submission order.

    ``episodes_of(submission_id)`` returns the per-episode rows (dicts with the metric columns).
    """
    entries = []
    for sub in submissions:
        rows = episodes_of(sub["id"])
        if not rows:
            continue
        est = {m.name: estimate(m, [r[m.name] for r in rows], method, seed) for m in SHOWN}
        plugins = {
            m: estimate(spec_of(m), [r[m] for r in rows], method, seed) for m in sorted(plugin_metric_keys(rows))
        }
        entries.append(
            Entry(
                0,
                sub["id"],
                sub["name"],
                sub["benchmark"],
                sub["checkpoint_sha256"],
                sub["manifest"],
                est,
                sub.get("created", ""),
                plugin_estimates=plugins,
            )
        )
    entries.sort(key=sort_key)
    for i, e in enumerate(entries, 1):
        e.rank = i
    return entries


def leaderboard(store: Any, benchmark: str | None = None, method: str = "normal", seed: int = 0) -> list[Entry]:
    """Ranked entries of a store, one benchmark or all.

    Entries are ranked within each benchmark and episode count: those played on the benchmark's full episode
    file first, then each partial group (the first N episodes) apart, largest N first.
    """
    subs = store.submissions(benchmark)
    out: list[Entry] = []
    for bench in sorted({s["benchmark"] for s in subs}):
        entries = rank_entries([s for s in subs if s["benchmark"] == bench], store.episodes, method, seed)
        full = (store.benchmark(bench) or {}).get("n_episodes")
        for e in entries:
            e.full_episodes = full
        # stable: keeps the ranked order inside a group
        entries.sort(key=lambda e: (e.partial, -e.episodes, e.waypoints))
        for group in entry_groups(entries):
            for i, e in enumerate(group[1], 1):
                e.rank = i
        out += entries
    return out


def entry_groups(entries: Sequence[Entry]) -> list[tuple[str, list[Entry]]]:
    """Consecutive entries of one benchmark and episode count, each with its title (shared by CLI and site)."""
    groups: list[tuple[str, list[Entry]]] = []
    for e in entries:
        title = e.benchmark
        if e.partial:
            title += f": partial, first {e.episodes} of {e.full_episodes} episodes (ranked apart from full entries)"
        if e.waypoints:
            title += f": tested with {e.waypoints} A* waypoints (the WP-N protocol; ranked apart)"
        if groups and groups[-1][0] == title:
            groups[-1][1].append(e)
        else:
            groups.append((title, [e]))
    return groups


def format_steps(n: int | None) -> str:
    if n is None:
        return "-"
    for unit, size in (("M", 1e6), ("k", 1e3)):
        if n >= size:
            return f"{n / size:.1f}{unit}"
    return str(n)


def format_duration(s: float | None) -> str:
    if s is None:
        return "-"
    h, rem = divmod(int(round(s)), 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{sec:02d}s"


COLUMNS = (
    "#",
    "name",
    "agent",
    *(m.label for m in SHOWN),
    "episodes",
    "train steps",
    "wall time",
    "curriculum",
    "inputs",
    "trained on",
)
LEFT_COLUMNS = {"name", "agent", "curriculum", "inputs", "trained on"}


def table_rows(entries: Sequence[Entry]) -> list[list[str]]:
    """Plain string cells in ``COLUMNS`` order (shared by the CLI table and the HTML site)."""
    return [
        [
            str(e.rank),
            e.name,
            e.kind,
            *(e.estimates[m.name].format(m.fmt) for m in SHOWN),
            str(e.episodes),
            format_steps(e.training_steps),
            format_duration(e.wall_time_s),
            e.curriculum,
            e.inputs,
            e.trained_on,
        ]
        for e in entries
    ]


def rich_table(entries: Sequence[Entry], title: str):
    """A ``rich.table.Table`` of ranked entries."""
    from rich.table import Table

    table = Table(title=title, caption=f"means ± 95% CI half-width over episodes; ranked by {ranking_rule()}")
    for col in COLUMNS:
        table.add_column(col, justify="left" if col in LEFT_COLUMNS else "right")
    for row in table_rows(entries):
        table.add_row(*row)
    return table
