"""What an evaluation returns (``EvalResult``) and how an agent fault is named (``AgentFault``): plain Python,
so that the leaderboard's parent process reads results without importing torch or the simulator."""

from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from statistics import fmean
from typing import Any


class AgentFault(Exception):
    """The agent broke the evaluation: ``reason`` (e.g. "agent raised in act", "NaN action") and ``detail``."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason, self.detail = reason, detail


def trace_of(exc: BaseException, limit: int = 4000) -> str:
    """The last ``limit`` characters of an exception's traceback (what a failure record keeps)."""
    return "".join(traceback.format_exception(exc))[-limit:]


@dataclass
class EvalResult:
    """Per-episode metrics (in episode order), kept trajectories and, for the leaderboard, whether it finished.

    A trajectory is ``{"episode", "xy" (T+1 poses), "yaw" (T+1), "actions" (T), "goal", "success"}``.
    """

    episodes: list[dict[str, Any]] = field(default_factory=list)
    trajectories: list[dict[str, Any]] = field(default_factory=list)
    ok: bool = True
    seconds: float = 0.0
    reason: str = ""
    detail: str = ""

    def summary(self) -> dict[str, float]:
        """Numeric metrics averaged per episode, plus ``episodes`` (the count)."""
        first = self.episodes[0] if self.episodes else {}
        keys = [k for k, v in first.items() if isinstance(v, int | float) and not isinstance(v, bool)]
        out = {k: fmean(float(e[k]) for e in self.episodes) for k in keys}
        out["episodes"] = float(len(self.episodes))
        return out
