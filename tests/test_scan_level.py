"""Levelling: a tilted scan fuses with its floor at z = 0 facing +z; meshes level whatever their up axis."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from benchmark.cli import main as cli_main
from scene_import import SceneBundle
from scene_import.compare import free_cell_agreement
from scene_import.level import axis_transform, level_mesh
from scene_import.procedural import box, material
from scene_import.scan import fuse_scan
from scene_import.sources import Y_UP_TO_Z_UP
from tests.scan_fixtures import scan_frames, scan_home, scan_root, tilted, written  # noqa: F401
from tests.scene_fixtures import two_rooms

TILT_DEG = 20.0


def floor_tilt_deg(mesh: trimesh.Trimesh, band: float = 0.03) -> float:
    """Angle to +z of the area-weighted normal of the near-horizontal faces within ``band`` of z = 0 (NaN where
    there are none: the floor is not at z = 0)."""
    centres, normals = mesh.triangles_center, mesh.face_normals
    sel = (np.abs(centres[:, 2]) < band) & (np.abs(normals[:, 2]) > 0.7)
    mean = (normals[sel] * np.sign(normals[sel, 2:3]) * mesh.area_faces[sel, None]).sum(axis=0)
    return float(np.degrees(np.arccos(mean[2] / np.linalg.norm(mean)))) if sel.any() else float("nan")


def turn(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis) / np.linalg.norm(axis)).as_matrix()
    return m


def furnished_home() -> trimesh.Trimesh:
    """``two_rooms`` with a table, a bed and a shelf standing on the floor (their mass makes "down" findable)."""
    wood = material([0.5, 0.35, 0.2, 1.0])
    parts = [box((0.4, 0.4, 0), (1.4, 1.2, 0.75), wood), box((3.5, 0.3, 0), (5.5, 1.8, 0.5), wood)]
    parts.append(box((0.2, 2.4, 0), (2.0, 2.8, 1.2), wood))
    scene = two_rooms(1.0)
    for p in parts:
        scene.add_geometry(p)
    return scene.to_geometry()


@pytest.mark.slow
def test_a_scan_tilted_by_20_degrees_fuses_level(scan_home, scan_frames, scan_root, tmp_path):  # noqa: F811
    folder = written(tilted(scan_frames, TILT_DEG, (1.0, 0.5, 0.0)), tmp_path / "tilted", "7scenes")
    twin = fuse_scan(folder, "tilted-twin", scan_root, voxel=0.05, texture_size=0)
    levelling = twin.meta["source"]["levelling"]
    assert abs(levelling["tilt_deg"] - TILT_DEG) < 2.0, levelling
    assert floor_tilt_deg(twin.load_mesh()) < 2.0
    assert abs(twin.meta["floor_z"]) < 0.03
    assert free_cell_agreement(scan_home, twin) >= 0.90  # levelled in place: the same floor, where it was


@pytest.mark.parametrize(
    "name, transform",
    [
        ("y-up", np.linalg.inv(Y_UP_TO_Z_UP)),
        ("tilted 20 deg", turn((1.0, 1.0, 0.0), TILT_DEG)),
        ("x-up and tilted", turn((0.0, 1.0, 0.0), -90.0) @ turn((1.0, 0.0, 0.0), TILT_DEG)),
    ],
)
def test_meshes_level_on_their_floor_whatever_the_up_axis(name, transform):
    home = furnished_home()
    moved = home.copy()
    moved.apply_transform(transform)
    assert not np.allclose(moved.bounds[:, 2], home.bounds[:, 2], atol=0.05)  # moved: floor not at z = 0 any more
    levelled, levelling = level_mesh(moved, "auto")
    assert floor_tilt_deg(levelled) < 2.0, (name, levelling)
    assert np.allclose(levelled.bounds[:, 2], home.bounds[:, 2], atol=0.05), levelled.bounds


def test_a_given_up_axis_turns_that_axis_to_z():
    np.testing.assert_allclose(axis_transform("y").transform, Y_UP_TO_Z_UP, atol=1e-12)
    np.testing.assert_allclose(axis_transform("-x").transform[:3, :3] @ [-1, 0, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(axis_transform("z").transform, np.eye(4))


def test_scenes_import_up_auto_levels_a_tilted_mesh(tmp_path, capsys):
    mesh = furnished_home()
    tilted_mesh = mesh.copy()
    tilted_mesh.apply_transform(turn((0.3, 1.0, 0.0), TILT_DEG))
    tilted_mesh.export(tmp_path / "tilted.glb")
    mesh.export(tmp_path / "straight.glb")
    root = str(tmp_path / "data")
    assert (
        cli_main(["scenes", "import", str(tmp_path / "straight.glb"), "--name", "straight", "--data-root", root]) == 0
    )
    argv = ["scenes", "import", str(tmp_path / "tilted.glb"), "--name", "lvl", "--up", "auto", "--data-root", root]
    assert cli_main(argv) == 0
    straight, lvl = SceneBundle.load("straight", root), SceneBundle.load("lvl", root)
    assert floor_tilt_deg(lvl.load_mesh()) < 2.0
    assert abs(lvl.navmap.area_m2 - straight.navmap.area_m2) / straight.navmap.area_m2 < 0.05
