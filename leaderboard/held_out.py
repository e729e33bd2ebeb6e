"""Homes no training run may use: those a registered benchmark holds out (``BenchmarkDef.held_out_homes``).

``check_trainable`` is the one check; ``benchmark.run_config.RunConfig`` calls it while validating a run's
homes, so ``benchmark run --scene/--scenes``, ``--resume`` and every ``benchmark study`` cell go through it before
anything is written.
"""

from __future__ import annotations

from collections.abc import Iterable

from .benchmarks import BenchmarkDef, builtin_benchmarks
from .errors import LeaderboardError


class HeldOutHome(LeaderboardError):
    """A training run that names a home a benchmark holds out."""


def holder_of(home: str) -> BenchmarkDef | None:
    """The registered benchmark that holds ``home`` out, or None."""
    return next((b for b in builtin_benchmarks() if home in b.held_out_homes), None)


def reserved_seeds(family: str) -> list[int]:
    """The seeds of ``family`` that registered benchmarks hold out, ascending."""
    benches = [b for b in builtin_benchmarks() if b.family == family]
    return sorted({b.home_seed(home) for b in benches for home in b.held_out_homes})


def free_seeds(family: str) -> str:
    """The seeds of ``family`` a run may train on, as ranges: ``0-99, 105 and up``."""
    parts, start = [], 0
    for seed in reserved_seeds(family):
        if seed > start:
            parts.append(str(start) if seed - 1 == start else f"{start}-{seed - 1}")
        start = max(start, seed + 1)
    return ", ".join([*parts, f"{start} and up"])


def check_trainable(homes: Iterable[str]) -> None:
    """Refuse (one line) the first of ``homes`` that a registered benchmark holds out, naming it, the benchmark
    and the family's free seeds."""
    from scene_import.families import scenes_label

    for home in homes:
        bench = holder_of(home)
        if bench is not None:
            raise HeldOutHome(
                f"home {home} is held out by benchmark {bench.name} (its test homes "
                f"{scenes_label(bench.held_out_homes)}; no training run may use them): train on other seeds of "
                f"{bench.family}, free: {free_seeds(bench.family)}"
            )
