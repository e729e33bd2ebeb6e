"""A study's statistics: t confidence intervals across seeds, a paired comparison on shared test episodes,
and sample efficiency from a run's training history."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

ALPHA = 0.05  # the Wilcoxon test's level, beside the bootstrap CI's
CI_LEVEL = 0.95
BOOTSTRAP = 4000
EFFICIENCY_THRESHOLD = 0.8
EFFICIENCY_WINDOW = 200  # finished final-goal episodes in the running success rate


@dataclass(frozen=True)
class MeanCI:
    """A mean and the half-width of its 95% interval (NaN with fewer than two values)."""

    mean: float
    half: float
    n: int

    def __str__(self) -> str:
        if self.n == 0:
            return "-"
        if math.isnan(self.half):
            return f"{self.mean:.3f}"
        return f"{self.mean:.3f} ± {self.half:.3f}"


def t_interval(values: Sequence[float]) -> MeanCI:
    """Mean and Student-t 95% half-width across seeds."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if len(x) == 0:
        return MeanCI(math.nan, math.nan, 0)
    if len(x) == 1:
        return MeanCI(float(x[0]), math.nan, 1)
    half = stats.t.ppf(0.5 + CI_LEVEL / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return MeanCI(float(x.mean()), float(half), len(x))


@dataclass(frozen=True)
class Paired:
    """Mean per-episode difference (this minus the reference), its bootstrap 95% CI and a Wilcoxon p-value."""

    mean: float
    low: float
    high: float
    p_value: float
    episodes: int
    rank_sign: int = 0  # the sign of the signed-rank sum: which way most of the episodes lean

    def verdict(self, what: str = "PointNav") -> str:
        """``beats`` / ``below`` only where both tests agree: the bootstrap CI of the mean difference excludes 0,
        and the Wilcoxon signed-rank test is under ``ALPHA`` with its ranks leaning the same way. A mean moved by a
        few failed episodes while most episodes tie, or lean the other way, is not called a difference."""
        if self.p_value < ALPHA and self.low > 0 and self.rank_sign > 0:
            return f"beats {what}"
        if self.p_value < ALPHA and self.high < 0 and self.rank_sign < 0:
            return f"below {what}"
        return f"not distinguishable from {what}"

    def __str__(self) -> str:
        return f"{self.mean:+.3f} [{self.low:+.3f}, {self.high:+.3f}], p = {self.p_value:.2g}"


def paired_difference(a: Sequence[float], b: Sequence[float], seed: int = 0) -> Paired:
    """Episode-by-episode comparison of ``a`` with ``b`` (the same test episodes, each averaged over seeds)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1 or len(a) == 0:
        raise ValueError(f"paired comparison needs two equal-length lists, got {a.shape} and {b.shape}")
    d = a - b
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), size=(BOOTSTRAP, len(d)))].mean(axis=1)
    low, high = np.quantile(means, [(1 - CI_LEVEL) / 2, (1 + CI_LEVEL) / 2])
    p = 1.0 if not np.any(d) else float(stats.wilcoxon(d, zero_method="zsplit").pvalue)
    moved = d[d != 0]
    rank_sign = int(np.sign(np.sum(np.sign(moved) * stats.rankdata(np.abs(moved))))) if len(moved) else 0
    return Paired(float(d.mean()), float(low), float(high), p, len(d), rank_sign)


def episodes_to_success(
    episode: Sequence[float],
    success: Sequence[float],
    stage: Sequence[float],
    final_stage: int | None,
    threshold: float = EFFICIENCY_THRESHOLD,
    window: int = EFFICIENCY_WINDOW,
) -> int | None:
    """Training episodes until the running success of final-goal episodes first reaches ``threshold``.

    Only episodes of the curriculum's ``final_stage`` (the goal alone, no waypoints) count towards the rate, over
    the last ``window`` of them; the answer counts every training episode before that point. None: not reached,
    or the curriculum never plays the final goal alone (WP-N).
    """
    if final_stage is None:
        return None
    ep, ok = np.asarray(episode), np.asarray(success, dtype=np.float64)
    final = np.asarray(stage) == final_stage
    ep, ok = ep[final], ok[final]
    if len(ok) < window:
        return None
    running = np.convolve(ok, np.ones(window) / window, mode="valid")  # running[k] ends at episode k+window-1
    hit = np.nonzero(running >= threshold - 1e-12)[0]
    return int(ep[hit[0] + window - 1]) if len(hit) else None
