"""What a run's budget buys: the curriculum stages it reaches, printed before training starts.

Curriculum schedules count finished episodes; budgets count env steps. The link is the mean episode length,
which falls as the agent learns: ``steps_per_episode`` is the preset's measured mean over a whole run (see
``benchmark.presets``), so the projection is an estimate, and the run's own log says what really happened.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from astarnav_core.errors import AstarNavError

FINAL_AT = 0.6  # the share of a run's episodes after which a suggested scale gives the goal alone (cpu: 0.58)


class BudgetTooSmall(AstarNavError):
    """The budget cannot reach the curriculum's final stage (raised only when asked to be strict)."""


@dataclass(frozen=True)
class SchedulePlan:
    """Projected episodes, the stages reached, and the share of the budget on the final goal alone."""

    episodes: int
    stages: list[tuple[str, int | None]]
    final_from: int | None
    final_share: float | None
    scale: float = 1.0

    def lines(self, budget: int) -> list[str]:
        out = [f"budget {budget:,} env steps ~ {self.episodes:,} training episodes"]
        for label, start in self.stages:
            if start is None:
                out.append(f"  {label}: when the success threshold is met")
            else:
                reached = "" if start < self.episodes else "  (not reached)"
                out.append(f"  {label}: from episode {start:,}{reached}")
        if self.final_share is not None:
            out.append(f"  final goal alone (plain PointNav) for ~{100 * self.final_share:.0f}% of the budget")
        return out

    def warning(self) -> str | None:
        if self.final_from is None:
            return None
        if self.final_from >= self.episodes:
            return (
                f"the budget ends before the curriculum reaches plain PointNav (episode {self.final_from:,}, "
                f"budget ~{self.episodes:,} episodes): raise --budget, or "
                f"{scale_advice(self.scale, self.episodes, self.final_from)}"
            )
        return None


def suggested_scale(scale: float, episodes: int, final_from: int, at: float = FINAL_AT) -> float:
    """The curriculum scale at which a schedule now giving the goal alone from episode ``final_from`` gives it
    from the ``at`` share of ``episodes`` (two significant digits)."""
    return float(f"{scale * at * max(1, episodes) / max(1, final_from):.2g}")


def scale_advice(scale: float, episodes: int, final_from: int) -> str:
    """What to pass so that ``episodes`` training episodes reach the goal alone (``FINAL_AT`` of the way in)."""
    return (
        f"--curriculum-scale {suggested_scale(scale, episodes, final_from):g} (now {scale:g}) to give the goal alone "
        f"from {100 * FINAL_AT:.0f}% of ~{episodes:,} episodes"
    )


def plan_schedule(curriculum: Any, budget: int, steps_per_episode: float) -> SchedulePlan:
    """The projection for ``curriculum`` (anything with ``schedule()`` and ``final_goal_from()``)."""
    episodes = int(budget / max(1.0, float(steps_per_episode)))
    final_from = curriculum.final_goal_from()
    share = None if final_from is None else max(0.0, 1.0 - final_from / max(1, episodes))
    return SchedulePlan(episodes, curriculum.schedule(), final_from, share, float(curriculum.scale))


def short_of_final(reached: dict[str, Any], final: int | None) -> bool:
    """Whether a curriculum that ended at ``reached`` (its ``stage_info()``) never got to its ``final`` stage."""
    stage = reached.get("stage")
    return final is not None and isinstance(stage, int) and stage < final


def unfinished_warning(curriculum: Any, reached: dict[str, Any]) -> str | None:
    """After training: why the test asks for what the run never trained on, when its curriculum (anything with
    ``final_stage()``) ended before its final stage; ``reached`` is the curriculum's ``stage_info()`` at the end."""
    final = curriculum.final_stage()
    if not short_of_final(reached, final):
        return None
    stage, episodes = reached["stage"], int(reached.get("episodes", 0))
    return (
        f"the budget ended at stage {stage} of {final} of {reached.get('curriculum')} after "
        f"{episodes:,} training episodes: the policy never trained on the final goal alone, which "
        "the test asks for (episodes here were longer than the preset's schedule assumes); raise --budget, or "
        f"train again with {scale_advice(float(curriculum.scale), episodes, int(curriculum.final_goal_from()))}"
    )


def format_minutes(m: float) -> str:
    """Minutes as people read them: ``12 min``, ``3.1 h``, ``8.2 days``."""
    if m < 10:
        return f"{m:.1f} min"
    return f"{m:.0f} min" if m < 120 else (f"{m / 60:.1f} h" if m < 48 * 60 else f"{m / 1440:.1f} days")
