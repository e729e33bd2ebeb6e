"""``benchmark scenes import`` of a vertex-coloured mesh bakes its colours into a texture SAPIEN renders.

A procedural home is written as a vertex-coloured PLY (its surfaces subdivided, each vertex given the colour of
its texture or material there), imported with and without baking, and rendered for real with SAPIEN.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from benchmark.cli import main as cli_main
from scene_import import SceneBundle, build_procedural
from scene_import.compare import compare_views
from scene_import.procedural import build_home
from scene_import.sources import load_mesh_file, reimport_source
from scene_import.texture import bake_scene_colours, has_vertex_colours, linear_to_srgb, scene_meshes
from tests.scene_fixtures import box_room_with_pillar

EDGE_M = 0.5  # vertex spacing of the coloured PLY: the colours are sampled this finely
TEXTURE_PX = 512


def sampled_colours(mesh: trimesh.Trimesh, edge: float) -> trimesh.Trimesh:
    """``mesh`` subdivided to ``edge`` m, each vertex given the sRGB colour its texture (or material) shows there."""
    vertices, faces, index = trimesh.remesh.subdivide_to_size(
        mesh.vertices, mesh.faces, edge, max_iter=20, return_index=True
    )
    corners = vertices[faces].reshape(-1, 3)
    parents = np.repeat(index, 3)
    bary = trimesh.triangles.points_to_barycentric(mesh.triangles[parents], corners)
    uv = np.einsum("nk,nkj->nj", bary, mesh.visual.uv[mesh.faces[parents]])
    out = trimesh.Trimesh(corners, np.arange(len(corners)).reshape(-1, 3), process=False)
    material = mesh.visual.material
    if material.baseColorTexture is None:  # a linear baseColorFactor: as the sRGB value a PLY holds
        colours = np.tile(linear_to_srgb(np.asarray(material.baseColorFactor)[:3]), (len(corners), 1))
    else:  # the texture's own sRGB texels (the homes' textured floors have a white factor)
        colours = material.to_color(uv)[:, :3]
    out.visual = trimesh.visual.ColorVisuals(out, vertex_colors=colours)
    return out


def chroma(rgb: np.ndarray) -> float:
    """Mean spread between the largest and smallest channel of RGB pixels (0 for grey)."""
    rgb = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    return float((rgb.max(axis=1) - rgb.min(axis=1)).mean())


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    """A data root with a procedural home, its vertex-coloured PLY imported baked (``home-ply``) and not
    (``home-grey``, ``--texture-size 0``)."""
    root = tmp_path_factory.mktemp("data")
    build_procedural("quantico", 0, name="home", data_root=root)
    scene, _ = build_home("quantico", 0)
    ply = trimesh.util.concatenate([sampled_colours(m, EDGE_M) for m in scene_meshes(scene)])
    ply.export(root / "home.ply")
    common = ["scenes", "import", str(root / "home.ply"), "--colours", "base", "--data-root", str(root)]
    assert cli_main([*common, "--name", "home-ply", "--texture-size", str(TEXTURE_PX)]) == 0
    assert cli_main([*common, "--name", "home-grey", "--texture-size", "0"]) == 0
    return root


@pytest.mark.slow
def test_the_ply_has_vertex_colours_and_no_uv_texture(root):
    (mesh,) = scene_meshes(load_mesh_file(root / "home.ply"))
    assert has_vertex_colours(mesh) and chroma(mesh.visual.vertex_colors[:, :3]) > 20


@pytest.mark.slow
def test_scene_json_records_what_was_baked(root, capsys):
    baked = SceneBundle.load("home-ply", root).meta["source"]["texture"]
    assert baked["baked"] and baked["size"] == TEXTURE_PX and baked["charts"] > 0 and baked["colours"] == "base"
    assert baked["meshes"] == {"vertex_coloured": 1, "uv_textured": 0, "untextured": 0}
    assert f"{TEXTURE_PX}x{TEXTURE_PX}" in baked["message"]
    grey = SceneBundle.load("home-grey", root).meta["source"]["texture"]
    assert not grey["baked"] and "--texture-size 0" in grey["message"]
    # the bake is randomised (UVAtlas): a re-import is never the same scene to the overwrite guard
    assert reimport_source(root / "home.ply", "home-ply", "z", 1.0, TEXTURE_PX, root) is None
    assert reimport_source(root / "home.ply", "home-grey", "z", 1.0, 0, root) is not None


@pytest.mark.slow
def test_the_baked_import_renders_coloured_and_close_to_the_original(root):
    original, baked, grey = (SceneBundle.load(n, root) for n in ("home", "home-ply", "home-grey"))
    cmp = compare_views(original, [baked, grey], points=3, yaws=4, size=32)  # BundleViewer views from 12 poses
    seen = {"home": cmp.reference, **cmp.others}
    assert chroma(np.stack(seen["home"])) > 15 and chroma(np.stack(seen["home-grey"])) < 3
    assert chroma(np.stack(seen["home-ply"])) > 0.5 * chroma(np.stack(seen["home"]))
    assert cmp.mae("home-ply") < 0.5 * cmp.mae("home-grey")


def test_uv_textures_are_kept_and_plain_meshes_stay_as_they_are(tmp_path):
    scene, _ = build_home("quantico", 0)  # floors carry UV textures, walls a material colour
    same, report = bake_scene_colours(scene, 256)
    assert same is scene and not report["baked"] and report["meshes"]["uv_textured"] > 0
    assert report["meshes"]["untextured"] > 0 and report["meshes"]["vertex_coloured"] == 0
    assert "nothing baked" in report["message"]
    plain = box_room_with_pillar()
    plain.export(tmp_path / "room.glb")
    assert (
        cli_main(["scenes", "import", str(tmp_path / "room.glb"), "--name", "room", "--data-root", str(tmp_path)]) == 0
    )
    meta = json.loads((tmp_path / "scenes" / "room" / "scene.json").read_text())
    assert not meta["source"]["texture"]["baked"] and meta["source"]["texture"]["meshes"]["vertex_coloured"] == 0


def test_bad_texture_options_are_one_line_errors(tmp_path, capsys):
    box_room_with_pillar().export(tmp_path / "room.glb")
    args = ["scenes", "import", str(tmp_path / "room.glb"), "--name", "bad", "--data-root", str(tmp_path)]
    assert cli_main([*args, "--texture-size", "-1"]) == 2
    assert "--texture-size -1" in capsys.readouterr().err
    assert not (tmp_path / "scenes" / "bad").exists()
