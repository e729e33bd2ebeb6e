"""A study's homes dimension (``--homes 1,4,16``): how many homes each run trains in, the first N seeds of the
family of ``--scene`` from its seed on; and ``--scenes FAMILY:A-B``, one such set."""

from __future__ import annotations

from astarnav_core.errors import AstarNavError
from scene_import.families import family_of, scene_family_names

MAX_HOMES = 64  # the cpu preset's training envs: every home needs one (``benchmark run --scenes`` refuses more)


class HomesError(AstarNavError):
    """A ``--homes`` or ``--scenes`` value a study cannot train on."""


def parse_homes(text: str) -> tuple[int, ...]:
    """``1,4,16``: distinct home counts >= 1, ascending."""
    parts = [t.strip() for t in str(text).split(",") if t.strip()]
    try:
        counts = [int(p) for p in parts]
    except ValueError:
        raise HomesError(f"--homes {text!r}: home counts are whole numbers, e.g. 1,4,16") from None
    if not counts or any(n < 1 for n in counts) or len(set(counts)) != len(counts):
        raise HomesError(f"--homes {text!r}: give distinct home counts >= 1, e.g. 1,4,16")
    if max(counts) > MAX_HOMES:
        raise HomesError(f"--homes {text!r}: at most {MAX_HOMES} homes (one training env each)")
    return tuple(sorted(counts))


def home_set(scene: str, n: int) -> tuple[str, ...]:
    """The ``n`` training homes that start at ``scene``: ``FAMILY-S`` .. ``FAMILY-(S+n-1)``."""
    if n == 1:
        return (scene,)
    fam = family_of(scene)
    if fam is None:
        raise HomesError(
            f"--homes: --scene {scene!r} is no FAMILY-SEED home of a registered family "
            f"({', '.join(scene_family_names())}), so it names no further homes"
        )
    family, seed = fam
    return tuple(f"{family}-{seed + k}" for k in range(n))


def scenes_as_homes(spec: str) -> tuple[str, int]:
    """``--scenes FAMILY:A-B`` as a study takes it: its first home (``--scene``) and its count (``--homes``)."""
    from benchmark.scene_spec import parse_scenes

    names = parse_scenes(spec)
    if home_set(names[0], len(names)) != names:
        raise HomesError(
            f"--scenes {spec}: a study trains on consecutive seeds of one family (FAMILY:A-B); "
            "train another list of homes with `benchmark run --scenes`"
        )
    return names[0], len(names)
