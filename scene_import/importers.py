"""``scenes import FILE``: the one place that picks the importer by the file's suffix.

``.yaml``/``.yml``: a ROS map_server map (``ros_map``); ``.sdf``/``.world``: a Gazebo world (``sdf_world``);
anything else: a mesh file (``sources.import_mesh``, which names the mesh formats it reads).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .bundle import SceneBundle
from .errors import SceneError
from .sources import import_mesh
from .texture import TEXTURE_SIZE

MAP_SUFFIXES = (".yaml", ".yml")
WORLD_SUFFIXES = (".sdf", ".world")


@dataclass(frozen=True)
class ImportOptions:
    """What ``scenes import`` was given; ``None`` where the user gave nothing (each importer has its defaults)."""

    up: str | None = None
    scale: float | None = None
    models: list[str] = field(default_factory=list)
    allow_missing_textures: bool = False
    texture_size: int | None = None
    colours: str | None = None


def source_kind(path: str | Path) -> str:
    """``map``, ``world`` or ``mesh``, by suffix."""
    suffix = Path(path).suffix.lower()
    return "map" if suffix in MAP_SUFFIXES else "world" if suffix in WORLD_SUFFIXES else "mesh"


def check_options(kind: str, opts: ImportOptions) -> None:
    """Refuse options that do not apply to this kind of file (they would be ignored silently)."""
    given = {
        "--up": opts.up is not None,
        "--scale": opts.scale is not None,
        "--allow-missing-textures": opts.allow_missing_textures,
        "--models": bool(opts.models),
        "--texture-size": opts.texture_size is not None,
        "--colours": opts.colours is not None,
    }
    mesh_only = ("--up", "--scale", "--allow-missing-textures", "--texture-size", "--colours")
    applies = {"mesh": mesh_only, "world": ("--models",), "map": ()}[kind]
    wrong = [flag for flag, on in given.items() if on and flag not in applies]
    if wrong:
        what = {"map": "a ROS map (.yaml)", "world": "a Gazebo world (.sdf/.world)", "mesh": "a mesh file"}[kind]
        verb = "does" if len(wrong) == 1 else "do"
        raise SceneError(
            f"{', '.join(wrong)} {verb} not apply to {what}: leave {'it' if len(wrong) == 1 else 'them'} out"
        )


def import_scene(
    path: str | Path,
    name: str,
    opts: ImportOptions = ImportOptions(),
    data_root: str | Path | None = None,
    overwrite: bool = False,
) -> SceneBundle:
    """Import a mesh, a ROS map or a Gazebo world as a bundle, chosen by the file's suffix."""
    kind = source_kind(path)
    check_options(kind, opts)
    if kind == "map":
        from .ros_map import import_ros_map

        return import_ros_map(path, name, data_root, overwrite)
    if kind == "world":
        from .sdf_world import import_sdf_world

        return import_sdf_world(path, name, opts.models, data_root, overwrite)
    return import_mesh(
        path,
        name,
        opts.up or "z",
        1.0 if opts.scale is None else opts.scale,
        data_root,
        overwrite,
        allow_missing_textures=opts.allow_missing_textures,
        texture_size=TEXTURE_SIZE if opts.texture_size is None else opts.texture_size,
        colours=opts.colours or "lit",
    )
