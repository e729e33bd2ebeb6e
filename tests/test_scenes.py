"""Scene bundles: procedural homes, mesh import, navmaps, SAPIEN rendering, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from scene_import import (
    AstarNavError,
    SceneBundle,
    SceneError,
    build_procedural,
    compute_navmap,
    import_mesh,
    scenes_dir,
)
from scene_import.bundle import as_mesh
from scene_import.navmap import NavMapConfig
from scene_import.procedural import build_home
from scene_import.sapien_scene import BundleViewer
from scene_import.sources import Y_UP_TO_Z_UP
from tests.scene_fixtures import T, box_room_with_pillar, two_rooms, two_rooms_with_sunken_block


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("data")


@pytest.fixture(scope="module")
def home(root) -> SceneBundle:
    return build_procedural("quantico", 0, data_root=root)


def test_procedural_homes_are_deterministic_and_plausible(tmp_path):
    for family in ("quantico", "pleasant"):
        a = build_procedural(family, 3, data_root=tmp_path / "a")
        b = build_procedural(family, 3, data_root=tmp_path / "b")
        assert a.sha256 == b.sha256
        layout = a.meta["layout"]
        assert 3 <= len(layout["rooms"]) <= 6
        w, d = layout["size"]
        assert 8 <= max(w, d) <= 15
        assert a.navmap.islands.max() == 1, "all rooms must be reachable"
        assert a.navmap.area_m2 > 0.5 * w * d
    q, p = build_home("quantico", 1)[1], build_home("pleasant", 1)[1]
    assert q["rooms"] != p["rooms"]


def test_render_depth_at_centre_matches_wall_distance(tmp_path):
    bundle = import_mesh_scene(box_room_with_pillar(), "box", tmp_path)
    viewer = BundleViewer(bundle, 64, 64)
    # from (0.8, 0.6) looking along +x the nearest surface straight ahead is the east wall's inner face at x=4
    frame = viewer.view(np.array([0.8, 0.6]), 0.0)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (64, 64, 3)
    centre = frame.depth[31:33, 31:33, 0].mean()
    assert abs(centre - 3.2) < 0.02
    # looking at the pillar (its west face at x=1.75) from (0.5, 1.5)
    frame = viewer.view(np.array([0.5, 1.5]), 0.0)
    assert abs(frame.depth[31:33, 31:33, 0].mean() - 1.25) < 0.02
    assert frame.rgb[28:36, 28:36, 1].mean() > frame.rgb[28:36, 28:36, 0].mean() + 30  # the pillar is green


def test_rooms_render_in_different_colours(home):
    viewer = BundleViewer(home, 64, 64)
    rooms = home.meta["layout"]["rooms"]
    means = []
    for r in rooms[:2]:
        x0, y0, x1, y1 = r["bounds"]
        xy = np.array([x0 + 0.6, (y0 + y1) / 2])
        xy = nearest_free(home, xy)
        frame = viewer.view(xy, np.pi)  # facing the room's west wall
        means.append(frame.rgb.reshape(-1, 3).astype(float).mean(axis=0))
        assert frame.depth.max() <= 10.0 and frame.depth.min() > 0.0
    assert np.linalg.norm(means[0] - means[1]) > 15


def nearest_free(bundle: SceneBundle, xy: np.ndarray) -> np.ndarray:
    nav = bundle.navmap
    cells = nav.cell_to_world(np.argwhere(nav.islands == nav.largest_island))
    return cells[np.argmin(np.linalg.norm(cells - xy, axis=1))]


def import_mesh_scene(scene: trimesh.Scene, name: str, root: Path, up: str = "z", suffix: str = ".glb") -> SceneBundle:
    path = root / f"{name}{suffix}"
    scene.export(path)
    return import_mesh(path, name, up=up, data_root=root)


def test_navmap_of_box_room_with_pillar_matches_analytic_area():
    nav = compute_navmap(as_mesh(box_room_with_pillar()))
    r = NavMapConfig().agent_radius
    expected = (4 - 2 * r) * (3 - 2 * r) - (0.5**2 + 4 * 0.5 * r + np.pi * r**2)
    assert abs(nav.area_m2 - expected) / expected < 0.03
    assert abs(nav.floor_z) < 1e-6
    assert nav.islands.max() == 1, "the pillar's inside must not be free"
    assert not nav.is_free(np.array([[2.0, 1.5]]))[0]
    assert nav.is_free(np.array([[1.0, 1.0]]))[0]


def test_narrow_doorway_disconnects_rooms():
    r = NavMapConfig().agent_radius
    narrow = compute_navmap(as_mesh(two_rooms(door_width=1.5 * r)))
    wide = compute_navmap(as_mesh(two_rooms(door_width=0.9)))
    a, b = np.array([1.5, 1.5]), np.array([4.5, 1.5])
    assert narrow.island_at(a) != narrow.island_at(b)
    assert wide.island_at(a) == wide.island_at(b) > 0


def test_inside_of_a_solid_overlapping_a_wall_and_the_floor_is_an_obstacle():
    """A block modelled from below the floor and pushed into a wall: its inside is no island of its own."""
    r = NavMapConfig().agent_radius
    plain = compute_navmap(as_mesh(two_rooms(door_width=0.9)))
    nav = compute_navmap(as_mesh(two_rooms_with_sunken_block(door_width=0.9)))
    assert nav.islands.max() == 1
    assert not nav.is_free(np.array([[0.5, 1.5]]))[0]
    # the block removes its inside part (x 0.1..1.0 beside the wall's clearance strip) grown by the radius
    removed = (1.0 + r - (T + r)) * (1.0 + 2 * r) - 2 * r**2 * (1 - np.pi / 4)
    assert abs((plain.area_m2 - nav.area_m2) - removed) < 0.03


def test_y_up_and_z_up_copies_give_the_same_map(tmp_path):
    scene = box_room_with_pillar()
    z_up = import_mesh_scene(scene, "zup", tmp_path)
    y_scene = scene.copy()
    y_scene.apply_transform(np.linalg.inv(Y_UP_TO_Z_UP))  # what a habitat / glTF y-up export looks like
    y_up = import_mesh_scene(y_scene, "yup", tmp_path, up="y", suffix=".obj")
    assert z_up.navmap.shape == y_up.navmap.shape
    assert (z_up.navmap.free == y_up.navmap.free).mean() > 0.999
    assert abs(z_up.navmap.area_m2 - y_up.navmap.area_m2) < 0.05
    assert y_up.meta["up"] == "y" and len(y_up.meta["source"]["sha256"]) == 64


def test_scale_is_applied(tmp_path):
    scene = box_room_with_pillar()
    scene.apply_scale(100.0)  # a mesh in centimetres
    path = export(scene, tmp_path / "cm.ply")
    with pytest.raises(SceneError, match="not a building"):
        import_mesh(path, "cm", data_root=tmp_path)
    scaled = import_mesh(path, "cm-scaled", scale=0.01, data_root=tmp_path)
    ref = compute_navmap(as_mesh(box_room_with_pillar()))
    assert abs(scaled.navmap.area_m2 - ref.area_m2) / ref.area_m2 < 0.01
    assert scaled.meta["scale"] == 0.01


@pytest.mark.slow
def test_scanned_twin_matches_the_original(home, root, tmp_path):
    from benchmark.cli import main
    from scene_import.bundle import write_bundle
    from scene_import.compare import compare_views
    from scene_import.scan import scan_bundle

    twin = scan_bundle(home, data_root=root, width=64, height=64, spacing=2.0, texture_size=1024, voxel=0.05)
    assert twin.meta["source"]["kind"] == "scan" and twin.meta["source"]["texture"]["baked"]
    assert (home.path / "scan" / "sparse" / "images.txt").is_file()
    a, b = home.navmap.area_m2, twin.navmap.area_m2
    assert abs(a - b) / a < 0.10
    free_xy = home.navmap.cell_to_world(np.argwhere(home.navmap.free))
    assert twin.navmap.is_free(free_xy).mean() >= 0.90
    # colour: the twin's views against the original's, and those of the same mesh without its texture
    mesh = twin.load_mesh()
    grey = write_bundle("grey-twin", trimesh.Scene(trimesh.Trimesh(mesh.vertices, mesh.faces)), {"kind": "test"}, root)
    cmp = compare_views(home, [twin, grey], points=4, yaws=3)
    assert cmp.mae(twin.name) <= 0.5 * cmp.mae(grey.name), (cmp.mae(twin.name), cmp.mae(grey.name))
    assert chroma(np.stack(cmp.others[twin.name])) > 3 * chroma(np.stack(cmp.others[grey.name])) + 5
    views = tmp_path / "views.png"
    assert main(["scenes", "show", twin.name, "--out", str(tmp_path / "top.png"), "--views", str(views),
                 "--data-root", str(root)]) == 0  # fmt: skip
    rgb_row = np.asarray(Image.open(views).convert("RGB"))[: Image.open(views).height // 2]
    assert chroma(rgb_row) > 8  # the RGB row of the views strip is in colour


def chroma(rgb: np.ndarray) -> float:
    """Mean spread between the largest and smallest channel of RGB pixels (0 for grey)."""
    rgb = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    return float((rgb.max(axis=1) - rgb.min(axis=1)).mean())


def test_vertex_colours_bake_into_a_texture_sapien_renders(tmp_path):
    """A room coloured per vertex (blue where y > 1.5, red elsewhere) renders in those colours once baked."""
    from scene_import.bundle import write_bundle
    from scene_import.texture import bake_vertex_colours

    m = as_mesh(box_room_with_pillar()).subdivide_to_size(0.4)
    m = trimesh.Trimesh(m.vertices, m.faces, process=False)
    north = (m.vertices[:, 1] > 1.5)[:, None]
    m.visual = trimesh.visual.ColorVisuals(m, vertex_colors=np.where(north, [[30, 30, 220, 255]], [[220, 30, 30, 255]]))
    baked, report = bake_vertex_colours(m, size=256)
    assert report.baked and "256x256" in report.message
    assert isinstance(baked.visual.material.baseColorTexture, Image.Image)
    bundle = write_bundle("baked", trimesh.Scene(baked), {"kind": "test"}, tmp_path)
    frame = BundleViewer(bundle, 64, 64).view(np.array([0.8, 1.5]), 0.0)  # facing the east wall: north is left
    left, right = frame.rgb[20:44, 4:24].reshape(-1, 3).mean(0), frame.rgb[20:44, 40:60].reshape(-1, 3).mean(0)
    assert left[2] > left[0] + 80 and right[0] > right[2] + 80
    plain = as_mesh(box_room_with_pillar())
    same, report = bake_vertex_colours(trimesh.Trimesh(plain.vertices, plain.faces))
    assert not report.baked and "no vertex colours" in report.message and len(same.faces) == len(plain.faces)


def test_lit_colours_table_undoes_the_renderers_lighting():
    from scene_import.delight import LEVELS, delight_table, texture_response

    response = texture_response()
    assert np.all(np.diff(response) > 0) and response[-1] < 240  # lit textures render darker
    table = delight_table()
    for level, seen in zip(LEVELS[2:-1], response[2:-1], strict=True):
        assert abs(int(table[int(round(seen))]) - level) <= 3


# ---- bad input: one clear error naming the file, nothing half-written ----


def assert_nothing_written(root: Path) -> None:
    folder = scenes_dir(root)
    leftovers = [p.name for p in folder.iterdir()] if folder.exists() else []
    assert [n for n in leftovers if n.startswith(".") or n == "bad"] == []


@pytest.mark.parametrize(
    "setup, match",
    [
        (lambda d: d / "missing.glb", "not found"),
        (lambda d: write(d / "mesh.stl", b"solid x\nendsolid x\n"), "unsupported mesh format"),
        (lambda d: write(d / "empty.obj", b"# nothing\n"), "empty"),
        (lambda d: write(d / "broken.glb", b"glTF not really"), "broken.glb"),
        (lambda d: export(wall_only(), d / "wall.ply"), "no floor"),
        (lambda d: export(tiny_closet(), d / "closet.obj"), "no free space"),
    ],
)
def test_bad_meshes_give_clear_errors(tmp_path, setup, match):
    path = setup(tmp_path)
    with pytest.raises(AstarNavError, match=match):
        import_mesh(path, "bad", data_root=tmp_path)
    assert_nothing_written(tmp_path)


def test_absurd_scale_is_refused(tmp_path):
    path = export(trimesh.Scene(box_room_with_pillar()), tmp_path / "room.glb")
    for scale in (0.0, -1.0, 1e6, float("nan")):
        with pytest.raises(SceneError, match="scale"):
            import_mesh(path, "bad", scale=scale, data_root=tmp_path)
    with pytest.raises(SceneError, match="not a building"):
        import_mesh(path, "bad", scale=1e-3, data_root=tmp_path)
    assert_nothing_written(tmp_path)


def test_bundle_with_missing_or_corrupt_files(tmp_path):
    bundle = import_mesh_scene(box_room_with_pillar(), "room", tmp_path)
    (bundle.path / "navmap.npz").write_bytes(b"not a zip")
    with pytest.raises(SceneError, match="navmap.npz: corrupt"):
        SceneBundle.load("room", tmp_path)
    (bundle.path / "navmap.npz").unlink()
    with pytest.raises(SceneError, match="navmap.npz: missing"):
        SceneBundle.load("room", tmp_path)
    bundle = import_mesh_scene(box_room_with_pillar(), "room2", tmp_path)
    with open(bundle.path / "mesh.glb", "ab") as fh:
        fh.write(b"x")
    with pytest.raises(SceneError, match="mesh.glb: corrupt"):
        SceneBundle.load("room2", tmp_path)
    (bundle.path / "scene.json").write_text("{")
    with pytest.raises(SceneError, match="scene.json: corrupt"):
        SceneBundle.load("room2", tmp_path)
    with pytest.raises(SceneError, match="unknown scene 'nope'.*room"):
        SceneBundle.load("nope", tmp_path)


def test_colmap_folder_without_poses(tmp_path):
    from scene_import.scan import fuse_scan

    (tmp_path / "scan" / "sparse").mkdir(parents=True)
    with pytest.raises(SceneError, match="no COLMAP model"):
        fuse_scan(tmp_path / "scan", "bad", data_root=tmp_path)
    import pycolmap

    rec = pycolmap.Reconstruction()
    rec.add_camera_with_trivial_rig(
        pycolmap.Camera(model="PINHOLE", width=8, height=8, params=[4, 4, 4, 4], camera_id=1)
    )
    rec.write_text(str(tmp_path / "scan" / "sparse"))
    with pytest.raises(SceneError, match="no posed images"):
        fuse_scan(tmp_path / "scan", "bad", data_root=tmp_path)
    assert_nothing_written(tmp_path)


def test_cli_build_list_show_and_errors(tmp_path, capsys, monkeypatch):
    from benchmark.cli import main

    root = str(tmp_path)
    assert main(["scenes", "build", "--family", "pleasant", "--seed", "2", "--data-root", root]) == 0
    assert "pleasant-2" in capsys.readouterr().out
    assert main(["scenes", "build", "--family", "pleasant", "--seed", "2", "--data-root", root]) == 2
    assert "already exists" in capsys.readouterr().err
    out_png = tmp_path / "top.png"
    views = tmp_path / "views.png"
    args = ["scenes", "show", "pleasant-2", "--out", str(out_png), "--views", str(views), "--data-root", root]
    assert main(args) == 0
    for png in (out_png, views):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    monkeypatch.chdir(tmp_path)  # the default map goes to the working folder, never over a file there
    assert main(["scenes", "show", "pleasant-2", "--views", "only-views.png", "--data-root", root]) == 0
    assert (tmp_path / "only-views.png").is_file() and not (tmp_path / "pleasant-2-top.png").exists()
    assert main(["scenes", "show", "pleasant-2", "--data-root", root]) == 0
    kept = (tmp_path / "pleasant-2-top.png").read_bytes()
    capsys.readouterr()
    assert main(["scenes", "show", "pleasant-2", "--data-root", root]) == 2
    assert "pleasant-2-top.png exists" in capsys.readouterr().err
    assert (tmp_path / "pleasant-2-top.png").read_bytes() == kept
    assert main(["scenes", "compare", "pleasant-2", "pleasant-2", "--size", "16", "--data-root", root]) == 0
    assert "pleasant-2: RGB mean absolute error 0.0 (0-255)" in capsys.readouterr().out
    assert main(["scenes", "list", "--data-root", root]) == 0
    assert "pleasant-2" in capsys.readouterr().out
    assert main(["scenes", "import", str(tmp_path / "nope.obj"), "--name", "x", "--data-root", root]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["scenes", "show", "../etc", "--data-root", root]) == 2
    meta = json.loads((scenes_dir(root) / "pleasant-2" / "scene.json").read_text())
    assert meta["source"] == {"kind": "procedural", "family": "pleasant", "seed": 2}


def write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def export(scene, path: Path) -> Path:
    scene.export(path)
    return path


def wall_only() -> trimesh.Scene:
    """A single vertical wall: nothing faces up, so there is no floor."""
    m = trimesh.Trimesh([[0, 0, 0], [3, 0, 0], [3, 0, 2.5], [0, 0, 2.5]], [[0, 1, 2], [0, 2, 3]])
    return trimesh.Scene(m)


def tiny_closet() -> trimesh.Scene:
    """A closed closet only 0.15 m wide inside: a floor, but no room for the agent's disc."""
    from tests.scene_fixtures import room_parts

    return trimesh.Scene(room_parts(0, 0, 0.35, 2.0, [0.5, 0.5, 0.5, 1.0]))


def test_missing_render_device_gives_one_clear_message(tmp_path):
    import os
    import subprocess
    import sys

    build_procedural("quantico", 1, data_root=tmp_path)
    env = dict(os.environ, VK_ICD_FILENAMES=str(tmp_path / "no_such_icd.json"))
    cmd = [sys.executable, "-m", "benchmark", "scenes", "scan", "quantico-1", "--data-root", str(tmp_path)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "mesa-vulkan-drivers" in proc.stderr and "Traceback" not in proc.stderr


def test_views_look_along_the_longest_free_ray():
    """``scenes show --views`` looks into the room: from a point by the west wall of a 4 m x 1 m corridor the
    longest free ray runs east, whatever side the nearest wall is on."""
    from scene_import.navmap import NavMap
    from scene_import.topdown import open_heading

    free = np.zeros((100, 40), dtype=bool)
    free[10:90, 10:30] = True  # 4 m (x) by 1 m (y) at 0.05 m
    nav = NavMap(free, np.zeros(2), 0.05, 0.0, ~free)
    assert open_heading(nav, np.array([0.6, 1.0])) == pytest.approx(0.0)  # east, along the corridor
    assert open_heading(nav, np.array([4.4, 1.0])) == pytest.approx(np.pi)  # from the east end: west
