"""``benchmark run --scenes SPEC``: the homes a run trains in, as ``FAMILY:A-B`` (seeds A..B of a registered family)
or ``NAME,NAME,...``; the label a multi-home run's default name carries; and the check that every home exists or
can be built, before anything is written."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from astarnav_core.errors import AstarNavError
from astarnav_core.paths import check_name, scenes_dir
from scene_import.families import consecutive_seeds, family_of, scene_family_names, scenes_label

__all__ = ["SceneSpecError", "check_homes_exist", "parse_scenes", "scenes_label", "scenes_option"]

_RANGE = re.compile(r"^(?P<a>\d+)-(?P<b>\d+)$")


class SceneSpecError(AstarNavError):
    """A ``--scenes`` value that names no usable set of homes."""


def parse_scenes(spec: str) -> tuple[str, ...]:
    """The home names of ``spec``: ``FAMILY:A-B`` gives ``FAMILY-A`` .. ``FAMILY-B``, a comma list its names."""
    spec = str(spec).strip()
    if ":" in spec:
        family, _, seeds = spec.partition(":")
        if family not in scene_family_names():
            raise SceneSpecError(
                f"--scenes {spec}: unknown family {family!r}; families: {', '.join(scene_family_names())}"
            )
        match = _RANGE.match(seeds)
        if match is None:
            raise SceneSpecError(f"--scenes {spec}: a range is FAMILY:A-B with whole seeds A <= B, e.g. {family}:0-3")
        a, b = int(match.group("a")), int(match.group("b"))
        if b < a:
            raise SceneSpecError(
                f"--scenes {spec}: the range ends ({b}) before it starts ({a}); write {family}:{b}-{a}"
            )
        return tuple(f"{family}-{seed}" for seed in range(a, b + 1))
    names = tuple(n.strip() for n in spec.split(","))
    for name in names:
        if not name:
            raise SceneSpecError(f"--scenes {spec}: an empty name; give FAMILY:A-B or NAME,NAME,...")
        check_name(name, f"scene name in --scenes {spec}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise SceneSpecError(f"--scenes {spec}: {', '.join(repeated)} given more than once")
    return names


def check_homes_exist(scenes: tuple[str, ...], root: Path, spec: str) -> None:
    """Every home is a scene of the data root or a ``FAMILY-N`` the family builds; else the missing one is named."""
    for name in scenes:
        if not (scenes_dir(root) / name).is_dir() and family_of(name) is None:
            raise SceneSpecError(
                f"--scenes {spec}: home {name} is no scene of this data root and no FAMILY-N of a registered "
                f"family ({', '.join(scene_family_names())}); import it first (`benchmark scenes import`)"
            )


def scenes_option(scenes: Sequence[str]) -> str:
    """The ``--scenes`` value of these homes: ``FAMILY:A-B`` for consecutive seeds of one family, else the names."""
    run = consecutive_seeds(scenes)
    return f"{run[0]}:{run[1]}-{run[2]}" if run else ",".join(scenes)
