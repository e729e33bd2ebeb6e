"""A benchmark's headroom: how far the A* oracle is above plain PointNav trained at the cpu budget.

A benchmark can separate training methods only where plain PointNav leaves room below the oracle (the privileged
upper bound). Both numbers come from the board's full entries (all held-out episodes, no test-time waypoints):
the oracle baseline's SPL, and the mean SPL of the plain PointNav policies trained with the cpu preset in one
home (one per seed), so the figure moves as runs are added and is never typed in by hand. Plain PointNav trained
in several homes (``benchmark run --scenes``) is shown beside it, per number of homes, not mixed into it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from .ranking import Entry

PLAIN_CURRICULUM, BUDGET_PRESET = "pointnav", "cpu"


@dataclass(frozen=True)
class Headroom:
    """Oracle SPL minus plain PointNav's (cpu preset) on one benchmark; None where the board lacks one of them."""

    benchmark: str
    oracle_spl: float | None
    plain_spl: float | None
    plain_runs: int
    more_homes: tuple[tuple[int, float, int], ...] = ()  # (training homes, plain PointNav's mean SPL, runs), N > 1

    @property
    def value(self) -> float | None:
        if self.oracle_spl is None or self.plain_spl is None:
            return None
        return self.oracle_spl - self.plain_spl

    def line(self) -> str:
        """One line for the CLI table and the site: the figure with its parts, or what is missing."""
        if self.value is not None:
            line = (
                f"headroom {self.value:+.3f} SPL: A* oracle {self.oracle_spl:.3f} - plain PointNav at the "
                f"{BUDGET_PRESET} budget {self.plain_spl:.3f} ({_runs(self.plain_runs)})"
            )
            more = [f"{spl:.3f} in {n} training homes ({_runs(k)})" for n, spl, k in self.more_homes]
            return line + (f"; plain PointNav {', '.join(more)}" if more else "")
        missing = [
            what
            for what, v in (("the A* oracle", self.oracle_spl), ("a plain PointNav run (cpu preset)", self.plain_spl))
            if v is None
        ]
        return f"headroom unknown: the board has no full entry of {' or '.join(missing)}"


def _runs(n: int) -> str:
    return "1 run" if n == 1 else f"mean of {n} runs"


def _full(e: Entry) -> bool:
    return not e.partial and not e.waypoints


def is_plain_pointnav(e: Entry) -> bool:
    """A policy trained with plain PointNav (no curriculum) at the cpu preset's budget."""
    return e.kind == "policy" and e.curriculum == PLAIN_CURRICULUM and e.manifest.get("preset") == BUDGET_PRESET


def headroom(entries: Sequence[Entry], benchmark: str) -> Headroom:
    """The headroom of ``benchmark`` from ranked ``entries`` (``leaderboard(store)``)."""
    full = [e for e in entries if e.benchmark == benchmark and _full(e)]
    oracles = [e.estimates["spl"].mean for e in full if e.kind == "oracle"]
    by_homes: dict[int, list[float]] = {}
    for e in full:
        if is_plain_pointnav(e):
            by_homes.setdefault(max(len(e.homes), 1), []).append(e.estimates["spl"].mean)
    plain = by_homes.pop(1, [])
    return Headroom(
        benchmark,
        max(oracles) if oracles else None,
        sum(plain) / len(plain) if plain else None,
        len(plain),
        tuple((n, sum(v) / len(v), len(v)) for n, v in sorted(by_homes.items())),
    )
