"""Gazebo worlds as scene bundles: an included model folder (box + textured OBJ with a scale), nested poses."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from astarnav_core.paths import scenes_dir
from benchmark.cli import main as cli_main
from scene_import import SceneBundle
from scene_import.sapien_scene import CAMERA_HEIGHT, BundleViewer
from scene_import.sdf_world import FLOOR_MARGIN_M
from tests.world_fixtures import CRATE_AT, CRATE_BOX, POST_AT, POST_RADIUS, SIGN_SIDE, STEP_RGB, STEP_SIDE, write_world

SIGN_AT = (CRATE_AT[0], CRATE_AT[1] + 1.2)  # the crate is yawed 90 deg: its +x is the world's +y
STEP_AT = (CRATE_AT[0], CRATE_AT[1] - 1.2)


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> tuple[Path, Path, SceneBundle]:
    """The world imported through the CLI with ``--models``: (folder, data root, bundle)."""
    folder = tmp_path_factory.mktemp("world")
    world = write_world(folder)
    root = folder / "data"
    argv = ["scenes", "import", str(world), "--name", "lab", "--models", str(folder / "models")]
    assert cli_main([*argv, "--data-root", str(root)]) == 0
    return folder, root, SceneBundle.load("lab", root)


def test_models_are_placed_by_their_composed_poses(lab):
    """The included crate at its include pose (yawed), its OBJ at the link + visual pose and scaled by 0.3, its
    COLLADA step in the file's centimetres, the nested post at group + post poses: each blocks the navmap where
    the poses put it, and nowhere else."""
    folder, _, bundle = lab
    nav = bundle.navmap
    blocked = lambda xy: bool(nav.obstacles[tuple(nav.world_to_cell(np.array(xy)))])  # noqa: E731
    assert blocked(CRATE_AT) and blocked(SIGN_AT) and blocked(POST_AT)
    assert blocked((SIGN_AT[0], SIGN_AT[1] + SIGN_SIDE / 2 - 0.05))
    assert not blocked((SIGN_AT[0], SIGN_AT[1] + SIGN_SIDE / 2 + 0.1))  # unscaled, the 2 m cube would reach 2.2
    assert not blocked((CRATE_AT[0] + 1.2, CRATE_AT[1]))  # without the yaw the sign would stand here
    assert blocked(STEP_AT) and blocked((STEP_AT[0], STEP_AT[1] - STEP_SIDE / 2 + 0.05))  # COLLADA, in cm
    assert not blocked((STEP_AT[0], STEP_AT[1] - STEP_SIDE / 2 - 0.1))
    assert not blocked((0.0, 2.0)) and nav.is_free(np.array([0.0, 0.0]))  # the group's own origin holds nothing

    mesh = trimesh.load(bundle.mesh_path, force="scene")
    sign = next(g for name, g in mesh.geometry.items() if "sign" in name)
    assert sign.visual.material.baseColorTexture is not None  # the OBJ's texture came along
    step = next(g for name, g in mesh.geometry.items() if "step" in name)
    assert tuple(step.visual.material.baseColorFactor) == STEP_RGB  # the COLLADA file's own colour
    ground = mesh.geometry["ground_0"].bounds
    post_lo_x = POST_AT[0] - POST_RADIUS
    assert ground[0][:2] == pytest.approx([post_lo_x - FLOOR_MARGIN_M, STEP_AT[1] - STEP_SIDE / 2 - FLOOR_MARGIN_M])
    assert bundle.meta["floor"].startswith("added at z = 0")
    assert bundle.meta["source"]["models"] == {
        "model://sun": "built in (a light)",
        "model://crate": str((folder / "models" / "crate").resolve()),
    }


def test_views_show_the_models_at_their_distance_and_texture(lab):
    """SAPIEN renders the world: depth to the crate's face and to the post as the poses say, and the OBJ's green and
    yellow checker texture on the sign."""
    _, _, bundle = lab
    viewer = BundleViewer(bundle, 32, 32)
    face_x = CRATE_AT[0] - CRATE_BOX / 2
    drop = CAMERA_HEIGHT - CRATE_BOX / 2  # look down at the face's middle
    pitch = math.atan2(drop, face_x)
    crate = viewer.view(np.array([0.0, 0.0]), 0.0, pitch)
    assert crate.depth[15:17, 15:17].mean() == pytest.approx(math.hypot(face_x, drop), abs=0.04)

    yaw = math.atan2(POST_AT[1], POST_AT[0])
    post = viewer.view(np.array([0.0, 0.0]), yaw)
    assert post.depth[15:17, 15:17].mean() == pytest.approx(math.hypot(*POST_AT) - POST_RADIUS, abs=0.04)

    eye = np.array([0.0, SIGN_AT[1]])
    sign = viewer.view(eye, 0.0, math.atan2(CAMERA_HEIGHT - SIGN_SIDE / 2, SIGN_AT[0] - SIGN_SIDE / 2))
    patch = sign.rgb[10:22, 10:22].reshape(-1, 3).astype(int)
    r, g, b = patch.T
    green = (g > r + 40) & (g > b + 40)
    yellow = (r > b + 60) & (g > b + 60) & (abs(r - g) < 60)
    assert green.mean() > 0.1 and yellow.mean() > 0.1, (green.mean(), yellow.mean())


def import_world(folder: Path, root: Path, capsys, *extra: str) -> tuple[int, str]:
    world = folder / "lab.world"
    code = cli_main(["scenes", "import", str(world), "--name", "w", *extra, "--data-root", str(root)])
    return code, capsys.readouterr().err.strip()


def test_a_missing_model_or_mesh_is_named(tmp_path, capsys, monkeypatch):
    """A model not on the search path names itself, the line and the folders searched; a missing mesh file names
    the file and the model's line; options for meshes are refused; nothing is written."""
    root = tmp_path / "data"
    monkeypatch.setenv("GAZEBO_MODEL_PATH", str(tmp_path / "elsewhere"))
    write_world(tmp_path / "a", model="shelf")
    code, err = import_world(tmp_path / "a", root, capsys, "--models", str(tmp_path / "a" / "models"))
    assert code == 2 and len(err.splitlines()) == 1
    for word in ("lab.world line 7", "'shelf'", str(tmp_path / "a" / "models"), str(tmp_path / "elsewhere")):
        assert word in err, (word, err)

    write_world(tmp_path / "b", mesh="gone.obj")
    code, err = import_world(tmp_path / "b", root, capsys, "--models", str(tmp_path / "b" / "models"))
    assert code == 2 and "model.sdf line 13" in err and "gone.obj not found" in err, err

    code, err = import_world(tmp_path / "b", root, capsys, "--scale", "2")
    assert code == 2 and "--scale" in err
    (tmp_path / "c.sdf").write_text('<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY a "b">]>\n<sdf><world/></sdf>\n')
    assert cli_main(["scenes", "import", str(tmp_path / "c.sdf"), "--name", "c", "--data-root", str(root)]) == 2
    assert "line 2: a DOCTYPE is not allowed" in capsys.readouterr().err
    assert not scenes_dir(root).exists() or not any(scenes_dir(root).iterdir())


BALL = """<model name="ball"><pose>0 -1 0.3 0 0 0</pose><link name="l"><visual name="v">
  <geometry><sphere><radius>0.3</radius></sphere></geometry></visual></link></model>"""


def test_a_ground_plane_is_cut_to_the_footprint(tmp_path):
    """Gazebo's ground_plane (built in when not on the path) is 100 m across: the floor keeps the models' footprint
    plus the margin, at the plane's height; a visual with no material is Gazebo's grey."""
    from scene_import.sdf_world import DEFAULT_COLOUR, import_sdf_world

    world = write_world(tmp_path)
    sun = "<include><uri>model://sun</uri></include>"
    world.write_text(world.read_text().replace(sun, f"<include><uri>model://ground_plane</uri></include>{BALL}"))
    bundle = import_sdf_world(world, "g", [tmp_path / "models"], data_root=tmp_path / "data")
    lo, hi = np.array(bundle.meta["bounds"])
    assert hi[0] - lo[0] < 6 and hi[1] - lo[1] < 7
    assert bundle.meta["floor"].startswith("the world's ground plane")
    assert bundle.navmap.obstacles[tuple(bundle.navmap.world_to_cell(np.array([0.0, -1.0])))]
    ball = trimesh.load(bundle.mesh_path, force="scene").geometry["ball::l::v"]
    assert np.allclose(np.asarray(ball.visual.material.baseColorFactor[:3]) / 255, DEFAULT_COLOUR[:3], atol=0.01)


def test_unsupported_geometry_is_named(tmp_path):
    """A geometry the importer does not draw is refused by name and line, not skipped."""
    from scene_import import SceneError
    from scene_import.sdf_world import import_sdf_world

    world = write_world(tmp_path)
    world.write_text(
        world.read_text().replace(
            "<cylinder><radius>0.2</radius><length>2</length></cylinder>", "<heightmap><uri>h.png</uri></heightmap>"
        )
    )
    with pytest.raises(SceneError, match=r"lab.world line 18: <heightmap> geometry is not supported"):
        import_sdf_world(world, "h", [tmp_path / "models"], data_root=tmp_path / "data")


@pytest.mark.slow
def test_a_world_bundle_trains_and_is_ranked_on_its_added_benchmark(lab):
    """The flow on a user's own scene: ``leaderboard add`` on the world, then ``benchmark run --scene`` trains there
    (smoke) and is ranked on that benchmark beside the random and A* oracle baselines."""
    import json

    from leaderboard import Store, leaderboard

    _, root, _ = lab
    data = ["--data-root", str(root)]
    assert cli_main(["leaderboard", "add", "lab-v1", "--scene", "lab", "--episodes", "3", *data]) == 0
    assert cli_main(["run", "--scene", "lab", "--preset", "smoke", "--budget", "512", *data]) == 0
    run_dir = next((root / "runs").glob("*lab*"))
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["train"]["steps"] >= 512 and metrics["leaderboard"]["benchmark"] == "lab-v1"
    with Store.open(root) as store:
        kinds = {e.kind for e in leaderboard(store, "lab-v1")}
    assert {"policy", "random", "oracle"} <= kinds, kinds
