"""Curricula by name, ManiSkill-style: ``@register_curriculum(name)`` on a builder, ``make_curriculum(name, ...)``.

Built in: ``pointnav``, ``wp2``..``wp10``, ``swp2``..``swp10``, ``fwp``, ``adaptive`` (``wp1`` and ``swp1`` are
accepted, unlisted: one waypoint is PointNav). A separate package adds more through the
``astar_nav_bench.curricula`` entry-point group (``astarnav_core.registry``).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from astarnav_core.registry import GROUPS, Registry
from scene_import.navmap import NavMap

from .errors import CurriculumError
from .providers import AdaptiveCurriculum, Curriculum, FWPCurriculum, SWPCurriculum, WaypointCurriculum
from .schedules import MAX_WAYPOINTS

Builder = Callable[..., Curriculum]  # builder(navmap, scale=1.0, **options) -> Curriculum


@dataclass(frozen=True)
class CurriculumSpec:
    """A registered curriculum: its builder, how many A* waypoints its agents get at test time, and whether
    ``curriculum_names()`` lists it."""

    name: str
    builder: Builder
    test_waypoints: int = 0
    listed: bool = True
    fixed: dict[str, Any] = field(default_factory=dict)  # arguments the name fixes (e.g. wp3: n=3)


CURRICULA: Registry[CurriculumSpec] = Registry("curriculum", GROUPS["curricula"], CurriculumError)


def register_curriculum(
    name: str, test_waypoints: int = 0, listed: bool = True, replace: bool = False, **fixed: Any
) -> Callable[[Builder], Builder]:
    """Decorator: register ``builder(navmap, scale=1.0, **options) -> Curriculum`` (a class or a function) as
    ``name``; ``fixed`` are constructor arguments the name stands for. ``test_waypoints``: N for agents that
    need N A* waypoints at test time (WP-N), 0 for the final goal alone."""

    def deco(builder: Builder) -> Builder:
        CURRICULA.add(name.lower(), CurriculumSpec(name.lower(), builder, int(test_waypoints), listed, fixed), replace)
        return builder

    return deco


def curriculum_spec(name: str) -> CurriculumSpec:
    """The registered curriculum ``name`` (case and surrounding blanks ignored); CurriculumError if unknown."""
    key = str(name).strip().lower()
    if key not in CURRICULA:
        raise CurriculumError(f"unknown curriculum {name!r}; known curricula: {', '.join(curriculum_names())}")
    return CURRICULA.get(key)


def curriculum_names() -> tuple[str, ...]:
    """The listed curricula, built-ins first, then those of plugins."""
    return tuple(n for n in CURRICULA.names() if CURRICULA.get(n).listed)


def uses_scale(name: str) -> bool:
    """Whether curriculum ``name``'s goals depend on the schedule's episode scale (SWP, FWP; not PointNav or
    WP-N). A plugin's builder that does not say so is taken to depend on it."""
    return bool(getattr(curriculum_spec(name).builder, "uses_scale", True))


def make_curriculum(name: str, navmap: NavMap, scale: float = 1.0, **kw: Any) -> Curriculum:
    """The curriculum called ``name`` on ``navmap``; ``kw`` go to its builder (e.g. FWP ``start``, adaptive
    ``window`` and ``threshold``). Unknown names, unknown options and bad values raise CurriculumError; a
    TypeError raised inside a builder is a bug and propagates."""
    spec = curriculum_spec(name)
    try:
        inspect.signature(spec.builder).bind(navmap, scale=scale, **spec.fixed, **kw)
    except TypeError as exc:  # an option that this curriculum does not take
        raise CurriculumError(f"curriculum {name!r}: {exc}") from exc
    return spec.builder(navmap, scale=scale, **spec.fixed, **kw)


def waypoints_at_test(name: str) -> int:
    """How many A* waypoints a ``name`` agent is tested with: N for WP-N (which trains with N waypoints in every
    episode and needs them at test time, as in the paper), 0 (the final goal alone) for every other curriculum."""
    return curriculum_spec(name).test_waypoints


register_curriculum("pointnav", n=1)(WaypointCurriculum)
register_curriculum("wp1", listed=False, n=1)(WaypointCurriculum)
register_curriculum("swp1", listed=False, max_n=1)(SWPCurriculum)
for _n in range(2, MAX_WAYPOINTS + 1):
    register_curriculum(f"wp{_n}", test_waypoints=_n, n=_n)(WaypointCurriculum)
for _n in range(2, MAX_WAYPOINTS + 1):
    register_curriculum(f"swp{_n}", max_n=_n)(SWPCurriculum)
register_curriculum("fwp")(FWPCurriculum)
register_curriculum("adaptive")(AdaptiveCurriculum)
