"""A bundle pins its files: ``pins.json`` holds the sha256 of each file the bundle writer wrote.

Every load hashes them once and refuses a changed file, naming it and the command that rebuilds the scene.
A bundle written before pins existed has no ``pins.json``: only its ``mesh.glb`` is checked (against
``scene.json``), as before. Rebuilding a scene from the same source (same mesh bytes) keeps everything else
in its folder: episode files, VAEs, scans.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

from astarnav_core.atomic import OWNER_MARKER

from .errors import SceneError

PINS = "pins.json"


def sha256_file(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_meta(folder: Path) -> dict[str, Any]:
    """``scene.json`` of a bundle folder as written, or {} when it is missing or unreadable."""
    try:
        meta = json.loads((Path(folder) / "scene.json").read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def rebuild_command(name: str, meta: dict[str, Any]) -> str:
    """The command that rebuilds scene ``name`` from the source its ``scene.json`` records."""
    src = meta.get("source") if isinstance(meta.get("source"), dict) else {}
    kind = src.get("kind")
    if kind == "procedural":
        return f"benchmark scenes build --family {src.get('family')} --seed {src.get('seed')} --name {name}"
    if kind == "scan" and src.get("twin_of"):
        return f"benchmark scenes scan {src['twin_of']} --out-name {name}"
    if kind == "scan":
        return f"benchmark scenes fuse {src.get('path')} --name {name}"
    if kind in ("ros-map", "gazebo-world"):  # their import takes no --up/--scale; a world names its model folders
        folders = sorted({str(Path(f).parent) for f in src.get("models", {}).values() if Path(f).is_absolute()})
        return " ".join(
            [f"benchmark scenes import {src.get('path')} --name {name}", *(f"--models {d}" for d in folders)]
        )
    if src.get("path"):
        up, scale = meta.get("up", "z"), meta.get("scale", 1.0)
        return f"benchmark scenes import {src['path']} --name {name} --up {up} --scale {scale}{texture_flags(src)}"
    return f"the command that made scene {name!r} (source: {src or 'unknown'})"


def texture_flags(source: dict[str, Any]) -> str:
    """The ``scenes import`` flags that bake an imported mesh's vertex colours as its ``source`` records."""
    from .texture import TEXTURE_SIZE

    size = source.get("texture_size", TEXTURE_SIZE)
    colours = (source.get("texture") or {}).get("colours", "lit")
    flags = f" --texture-size {size}" if size != TEXTURE_SIZE else ""
    return flags + (f" --colours {colours}" if colours != "lit" else "")


def write_pins(folder: Path, files: tuple[str, ...]) -> None:
    """Record the sha256 of ``files`` (names inside ``folder``) in ``folder/pins.json``."""
    pins = {f: sha256_file(Path(folder) / f) for f in files}
    (Path(folder) / PINS).write_text(json.dumps(pins, indent=2) + "\n")


def read_pins(folder: Path) -> dict[str, str] | None:
    """The pinned hashes of a bundle folder (None: written before pins existed)."""
    path = Path(folder) / PINS
    if not path.is_file():
        return None
    try:
        pins = json.loads(path.read_text())
        if not isinstance(pins, dict) or not all(isinstance(v, str) for v in pins.values()):
            raise ValueError("expected an object of file name -> sha256")
    except ValueError as exc:
        raise SceneError(f"{path}: corrupt ({exc}); rebuild the scene: {rebuild_hint(Path(folder))}") from exc
    return pins


def rebuild_hint(folder: Path) -> str:
    return f"`{rebuild_command(folder.name, read_meta(folder))} --overwrite`"


def check_pins(folder: Path, pins: dict[str, str]) -> None:
    """Refuse a bundle whose pinned file changed: SceneError naming the file and the rebuild command."""
    for name, pinned in pins.items():
        path = Path(folder) / name
        found = sha256_file(path) if path.is_file() else "missing"
        if found != pinned:
            raise SceneError(
                f"{path}: corrupt or changed since the bundle was written (sha256 {found[:12]}..., pinned "
                f"{pinned[:12]}...); restore it, or rebuild the scene from its source: {rebuild_hint(Path(folder))} "
                "(a rebuild that gives the same mesh keeps the folder's episodes and benchmarks)"
            )


def same_scene(old: Path, new: Path) -> bool:
    """Whether bundle ``new`` has the mesh and navmap ``old`` was written with (its pins; an old bundle: its mesh)."""
    try:
        pinned = read_pins(old) or {"mesh.glb": read_meta(old).get("mesh_sha256")}
    except SceneError:
        return False
    fresh = read_pins(new) or {}
    return all(pinned.get(f) == fresh.get(f) for f in ("mesh.glb", "navmap.npz") if f in pinned)


def carry_over(old: Path, new: Path, own: tuple[str, ...]) -> list[str]:
    """Link (or copy) every entry of ``old`` except the bundle's ``own`` files into ``new``; their names."""
    skip = {*own, PINS, OWNER_MARKER}
    moved = []
    for entry in sorted(Path(old).iterdir()):
        if entry.name in skip or entry.name.startswith("."):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, Path(new) / entry.name, symlinks=True, copy_function=_link_or_copy)
        else:
            _link_or_copy(entry, Path(new) / entry.name)
        moved.append(entry.name)
    return moved


def _link_or_copy(src: Any, dst: Any) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)
