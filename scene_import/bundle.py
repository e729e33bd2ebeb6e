"""Scene bundles: ``scene.json`` + ``mesh.glb`` (z-up, meters) + ``navmap.npz`` in ``<data_root>/scenes/<name>``,
their hashes pinned in ``pins.json`` (``scene_import.pins``) and checked at every load."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from astarnav_core.atomic import atomic_dir, write_json
from astarnav_core.paths import check_name, scenes_dir

from .errors import SceneError
from .navmap import NavMap, NavMapConfig, compute_navmap
from .pins import carry_over, check_pins, read_pins, same_scene, sha256_file, write_pins

FORMAT_VERSION = 1
MAX_EXTENT_M = 200.0  # larger than any building we expect; catches meshes in mm or cm
MIN_NAVIGABLE_M2 = 1.0  # the largest island must hold a 1 m episode (tasks.episodes.MIN_GEODESIC)
FILES = ("scene.json", "mesh.glb", "navmap.npz")


__all__ = ["FILES", "SceneBundle", "as_mesh", "list_scene_names", "sha256_file", "write_bundle"]


def as_mesh(scene_or_mesh: trimesh.Scene | trimesh.Trimesh) -> trimesh.Trimesh:
    """One triangle mesh (world frame) of a trimesh scene or mesh, for geometry queries."""
    if isinstance(scene_or_mesh, trimesh.Scene):
        if len(scene_or_mesh.geometry) == 0:
            raise SceneError("mesh is empty (no geometry)")
        mesh = (
            scene_or_mesh.to_geometry()
            if hasattr(scene_or_mesh, "to_geometry")
            else scene_or_mesh.dump(concatenate=True)
        )
    else:
        mesh = scene_or_mesh
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise SceneError("mesh is empty (no triangles)")
    return mesh


def build_hint(name: str) -> str:
    """How to build scene ``name`` when it is a missing home of a registered family (``quantico-3``), else ''."""
    from .families import family_of  # families builds bundles: imported here, not at the top

    fam = family_of(name)
    return f"; build it with `benchmark scenes build --family {fam[0]} --seed {fam[1]}`" if fam else ""


@dataclass
class SceneBundle:
    """A loaded scene bundle: its folder, metadata and navmap."""

    path: Path
    meta: dict[str, Any]
    navmap: NavMap

    @property
    def name(self) -> str:
        return self.meta["name"]

    @property
    def mesh_path(self) -> Path:
        return self.path / "mesh.glb"

    @property
    def sha256(self) -> str:
        """Hash of the bundle's mesh: what datasets, VAEs and episode files refer to."""
        return self.meta["mesh_sha256"]

    def load_mesh(self) -> trimesh.Trimesh:
        return as_mesh(trimesh.load(self.mesh_path, force="scene"))

    @classmethod
    def load(cls, name: str, data_root: str | Path | None = None) -> SceneBundle:
        """Load and validate a bundle; raises SceneError naming the missing or corrupt file."""
        folder = scenes_dir(data_root) / check_name(name)
        return cls.load_dir(folder)

    @classmethod
    def load_dir(cls, folder: Path) -> SceneBundle:
        folder = Path(folder)
        if not folder.is_dir():
            known = ", ".join(list_scene_names(folder.parent)) or "none"
            raise SceneError(
                f"unknown scene {folder.name!r} (no folder {folder}); known scenes: {known}{build_hint(folder.name)}"
            )
        for f in FILES:
            if not (folder / f).is_file():
                raise SceneError(f"{folder / f}: missing from the scene bundle")
        pins = read_pins(folder)
        if pins is not None:
            check_pins(folder, pins)
        try:
            meta = json.loads((folder / "scene.json").read_text())
            if meta.get("format_version") != FORMAT_VERSION:
                raise ValueError(f"format_version {meta.get('format_version')!r}, expected {FORMAT_VERSION}")
        except (json.JSONDecodeError, ValueError, AttributeError) as exc:
            raise SceneError(f"{folder / 'scene.json'}: corrupt ({exc})") from exc
        if pins is None and sha256_file(folder / "mesh.glb") != meta.get("mesh_sha256"):
            raise SceneError(f"{folder / 'mesh.glb'}: corrupt (sha256 differs from scene.json)")
        return cls(path=folder, meta=meta, navmap=NavMap.load(folder / "navmap.npz"))


def list_scene_names(folder: Path) -> list[str]:
    """Names of complete-looking bundles in a scenes folder."""
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if (p / "scene.json").is_file() and not p.name.startswith("."))


def write_bundle(
    name: str,
    scene: trimesh.Scene,
    source: dict[str, Any],
    data_root: str | Path | None = None,
    config: NavMapConfig = NavMapConfig(),
    overwrite: bool = False,
    extra: dict[str, Any] | None = None,
    navmap: NavMap | None = None,
) -> SceneBundle:
    """Compute the navmap of a z-up metric scene (unless the caller has: ``navmap``) and write the bundle
    atomically (temp dir, rename)."""
    check_name(name)
    final = scenes_dir(data_root) / name
    if final.exists() and not overwrite:
        raise SceneError(f"scene {name!r} already exists at {final} (pass --overwrite to replace it)")
    mesh = as_mesh(scene)
    check_finite(mesh)
    extent = mesh.bounds[1] - mesh.bounds[0]
    if not np.all(np.isfinite(extent)) or extent[:2].max() > MAX_EXTENT_M or extent[:2].max() < 0.5:
        raise SceneError(f"mesh is {extent.round(3).tolist()} m across: not a building (check --scale and --up)")
    navmap = navmap if navmap is not None else compute_navmap(mesh, config)
    if navmap.largest_area_m2 < MIN_NAVIGABLE_M2:
        raise SceneError(
            f"the largest navigable area is {navmap.largest_area_m2:.2f} m^2, below the "
            f"{MIN_NAVIGABLE_M2:g} m^2 a PointNav scene needs (episodes are >= 1 m long): not a room "
            "(check --scale and --up)"
        )
    with atomic_dir(final, "scene", overwrite=overwrite) as tmp:
        scene.export(tmp / "mesh.glb")
        navmap.save(tmp / "navmap.npz")
        meta = {
            "format_version": FORMAT_VERSION,
            "name": name,
            "source": source,
            "mesh_sha256": sha256_file(tmp / "mesh.glb"),
            "bounds": mesh.bounds.tolist(),
            "floor_z": navmap.floor_z,
            "agent": {"radius": config.agent_radius, "height": config.agent_height, "max_climb": config.max_climb},
            "navmap": {
                "resolution": navmap.resolution,
                "origin": navmap.origin.tolist(),
                "shape": list(navmap.shape),
                "islands": int(navmap.islands.max()),
                "largest_island": navmap.largest_island,
            },
            "navigable_area_m2": round(navmap.area_m2, 3),
            "largest_island_area_m2": round(navmap.largest_area_m2, 3),
        }
        if extra:
            meta.update(extra)
        write_json(tmp / "scene.json", meta)
        write_pins(tmp, FILES)
        if overwrite and final.is_dir() and same_scene(final, tmp):
            carry_over(final, tmp, FILES)  # the same scene rebuilt: its episodes, VAEs and scans still hold
    return SceneBundle.load_dir(final)


def check_finite(mesh: trimesh.Trimesh) -> None:
    """Refuse a mesh with NaN or infinite vertices (a broken export), with the counts."""
    bad = ~np.isfinite(mesh.vertices).all(axis=1)
    if bad.any():
        faces = int(bad[mesh.faces].any(axis=1).sum())
        raise SceneError(
            f"mesh has {int(bad.sum())} of {len(bad)} vertices that are not finite (NaN or inf), in {faces} of "
            f"{len(mesh.faces)} triangles: the file is broken; repair or export it again"
        )


def remove_bundle(name: str, data_root: str | Path | None = None) -> None:
    """Delete a bundle folder."""
    shutil.rmtree(scenes_dir(data_root) / check_name(name))
