"""Scene families: named builders of scenes ``<family>-<seed>``, built when a command needs one that is missing.

The procedural homes (``quantico``, ``pleasant``) and the Gibson-scale ones (``gibson-quantico``,
``gibson-pleasant``) register here; a separate package adds a family with
``@register_scene_family(name)`` in a module named by an entry point of the ``astar_nav_bench.scenes`` group.
A builder is ``build(seed, name=None, data_root=None, overwrite=False) -> SceneBundle``. ``scenes_label`` names a
list of homes compactly (run names, the leaderboard's ``trained on`` column).
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path

from astarnav_core.registry import GROUPS, Registry

from .bundle import SceneBundle
from .errors import SceneError
from .gibson_homes import GIBSON_FAMILIES, build_gibson_bundle
from .procedural import FAMILIES
from .sources import build_procedural

SceneBuilder = Callable[..., SceneBundle]
SCENE_FAMILIES: Registry[SceneBuilder] = Registry("scene family", GROUPS["scenes"], SceneError)
_NAME = re.compile(r"^(?P<family>[A-Za-z][\w.-]*?)-(?P<seed>\d+)$")


def register_scene_family(name: str, replace: bool = False) -> Callable[[SceneBuilder], SceneBuilder]:
    """Decorator: register ``build(seed, name=None, data_root=None, overwrite=False) -> SceneBundle``."""
    return SCENE_FAMILIES.decorator(name, replace)


def scene_family_names() -> list[str]:
    return SCENE_FAMILIES.names()


def build_family_scene(
    family: str, seed: int, name: str | None = None, data_root: str | Path | None = None, overwrite: bool = False
) -> SceneBundle:
    """Build scene ``name`` (default ``<family>-<seed>``) with the registered family's builder."""
    return SCENE_FAMILIES.get(family)(int(seed), name=name, data_root=data_root, overwrite=overwrite)


def family_of(scene: str) -> tuple[str, int] | None:
    """``(family, seed)`` when ``scene`` is named ``<family>-<seed>`` for a registered family, else None."""
    match = _NAME.match(scene)
    if match is None or match.group("family") not in SCENE_FAMILIES:
        return None
    return match.group("family"), int(match.group("seed"))


def consecutive_seeds(scenes: Sequence[str]) -> tuple[str, int, int] | None:
    """``(family, first seed, last seed)`` when ``scenes`` are consecutive seeds of one registered family, else None."""
    fams = [family_of(s) for s in scenes]
    if not fams or not all(fams) or len({f[0] for f in fams}) != 1:  # type: ignore[index]
        return None
    seeds = [f[1] for f in fams]  # type: ignore[index]
    if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        return None
    return fams[0][0], seeds[0], seeds[-1]  # type: ignore[index]


def scenes_label(scenes: tuple[str, ...]) -> str:
    """What a run name says of its homes: the one home's name, ``FAMILY-A-B`` for consecutive seeds of one family,
    else the first home, the count and a hash of the list (``quantico-0-3homes-1a2b3c``)."""
    if len(scenes) == 1:
        return scenes[0]
    run = consecutive_seeds(scenes)
    if run is not None:
        return f"{run[0]}-{run[1]}-{run[2]}"
    digest = hashlib.sha256(",".join(scenes).encode()).hexdigest()[:6]
    return f"{scenes[0]}-{len(scenes)}homes-{digest}"


def _procedural(
    family: str, seed: int, name: str | None = None, data_root: str | Path | None = None, overwrite: bool = False
) -> SceneBundle:
    return build_procedural(family, seed, name=name, data_root=data_root, overwrite=overwrite)


for _family in FAMILIES:
    register_scene_family(_family)(partial(_procedural, _family))
for _family in GIBSON_FAMILIES:
    register_scene_family(_family)(partial(build_gibson_bundle, _family))
