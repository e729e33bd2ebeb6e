"""Paths under a data root written as ``${DATA_ROOT}/...`` in what a study's archive keeps, so that it names no
machine, and read back under another data root."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT_TOKEN = "${DATA_ROOT}"


def _map_strings(obj: Any, fn: Callable[[str], str]) -> Any:
    """``obj`` (JSON: dicts, lists, scalars) with ``fn`` applied to every string in it."""
    if isinstance(obj, str):
        return fn(obj)
    if isinstance(obj, dict):
        return {k: _map_strings(v, fn) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_map_strings(v, fn) for v in obj]
    return obj


def portable(obj: Any, root: Path) -> Any:
    """``obj`` with every string that names a path under ``root`` rewritten as ``${DATA_ROOT}/...``."""
    prefix = str(Path(root).resolve())
    under = lambda t: t == prefix or t.startswith(prefix + "/")  # noqa: E731
    return _map_strings(obj, lambda t: ROOT_TOKEN + t[len(prefix) :] if under(t) else t)


def localised(obj: Any, root: Path) -> Any:
    """The inverse of ``portable``: ``${DATA_ROOT}`` becomes ``root``."""
    prefix = str(Path(root).resolve())
    return _map_strings(obj, lambda t: prefix + t[len(ROOT_TOKEN) :] if t.startswith(ROOT_TOKEN) else t)


def portable_run_json(path: Path, root: Path) -> dict[str, Any]:
    """A run's JSON file with the data root's paths made portable; another data root's run it reused
    (``trained_by``) is named, not located."""
    data = portable(json.loads(path.read_text()), root)
    if path.name == "config.json" and not str(data.get("trained_by") or ROOT_TOKEN).startswith(ROOT_TOKEN):
        data["trained_by"] = Path(data["trained_by"]).name
    return data
