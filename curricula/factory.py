"""Curricula by name: ``pointnav``, ``wp1``..``wp10``, ``swp1``..``swp10``, ``fwp``, ``adaptive``."""

from __future__ import annotations

import re
from typing import Any

from scene_import.navmap import NavMap

from .errors import CurriculumError
from .providers import AdaptiveCurriculum, Curriculum, FWPCurriculum, SWPCurriculum, WaypointCurriculum
from .schedules import MAX_WAYPOINTS

CURRICULUM_NAMES = (
    ("pointnav",)
    + tuple(f"wp{n}" for n in range(2, MAX_WAYPOINTS + 1))
    + tuple(f"swp{n}" for n in range(2, MAX_WAYPOINTS + 1))
    + ("fwp", "adaptive")
)


def make_curriculum(name: str, navmap: NavMap, scale: float = 1.0, **kw: Any) -> Curriculum:
    """The curriculum called ``name`` on ``navmap``; ``kw`` go to its constructor (e.g. FWP ``start``,
    adaptive ``window`` and ``threshold``). Unknown names and bad values raise CurriculumError."""
    key = str(name).strip().lower()
    match = re.fullmatch(r"(s?wp)(\d+)", key)
    try:
        if key == "pointnav":
            return WaypointCurriculum(navmap, 1, scale, **kw)
        if match:
            n = int(match.group(2))
            if not 1 <= n <= MAX_WAYPOINTS:
                raise CurriculumError(
                    f"curriculum {name!r}: number of waypoints {n} is outside 1..{MAX_WAYPOINTS}"
                )
            cls = SWPCurriculum if match.group(1) == "swp" else WaypointCurriculum
            return cls(navmap, n, scale, **kw)
        if key == "fwp":
            return FWPCurriculum(navmap, scale, **kw)
        if key == "adaptive":
            return AdaptiveCurriculum(navmap, scale, **kw)
    except TypeError as exc:  # an option that this curriculum does not take
        raise CurriculumError(f"curriculum {name!r}: {exc}") from exc
    raise CurriculumError(f"unknown curriculum {name!r}; known curricula: {', '.join(CURRICULUM_NAMES)}")


def waypoints_at_test(name: str) -> int:
    """How many A* waypoints a ``name`` agent is tested with: N for WP-N (which trains with N waypoints in every
    episode and needs them at test time, as in the paper), 0 (the final goal alone) for every other curriculum."""
    match = re.fullmatch(r"wp(\d+)", str(name).strip().lower())
    return int(match.group(1)) if match and int(match.group(1)) > 1 else 0

