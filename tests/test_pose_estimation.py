"""Poses when there are none: estimated poses of a rendered walk-through against the withheld true ones."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from scene_import.bundle import write_bundle
from scene_import.errors import SceneError
from scene_import.pose_accuracy import ate_rmse, moved_extrinsics, rigid_alignment, score_method
from scene_import.pose_estimation import estimate_poses, read_unposed_frames
from scene_import.walkthrough import write_walkthrough
from tests.scene_fixtures import box_room_with_pillar


@pytest.fixture(scope="module")
def box_walk(tmp_path_factory) -> Path:
    """A short walk (8 frames, 64 px) through a flat-coloured box room with a pillar."""
    root = tmp_path_factory.mktemp("box")
    bundle = write_bundle("box", box_room_with_pillar(), {"kind": "test"}, root)
    write_walkthrough(bundle, root / "walk", frames=8, width=64, height=64, step=0.1, stops=2)
    return root / "walk"


def test_rigid_alignment_recovers_a_known_motion():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(20, 3))
    motion = trimesh.transformations.rotation_matrix(0.7, [0.2, 0.3, 1.0])
    motion[:3, 3] = [1.0, -2.0, 0.5]
    moved = pts @ motion[:3, :3].T + motion[:3, 3]
    assert np.allclose(rigid_alignment(pts, moved), motion, atol=1e-9)
    truth = [np.linalg.inv(trimesh.transformations.translation_matrix(p)) for p in pts]
    ate, align = ate_rmse(moved_extrinsics(truth, motion), truth)
    assert ate < 1e-9 and np.allclose(align, np.linalg.inv(motion), atol=1e-9)


def test_unposed_folder_reads_and_its_bad_frames_are_named(box_walk, tmp_path):
    frames = read_unposed_frames(box_walk)
    assert len(frames) == 8 and all("extrinsic" not in f for f in frames)
    assert frames[0]["K"].shape == (3, 3) and (frames[0]["width"], frames[0]["height"]) == (64, 64)
    bad = tmp_path / "bad"
    shutil.copytree(box_walk, bad)
    Image.new("RGB", (32, 32)).save(bad / "rgb" / "00003.png")
    with pytest.raises(SceneError, match=r"00003.png: 32x32 px, intrinsics.json says 64x64"):
        read_unposed_frames(bad)
    (bad / "depth" / "00007.png").unlink()
    with pytest.raises(SceneError, match="8 colour images but 7 depth images"):
        read_unposed_frames(bad)


def test_odometry_names_the_frame_pair_it_cannot_link(box_walk, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(box_walk, broken)
    Image.fromarray(np.zeros((64, 64), np.uint16)).save(broken / "depth" / "00005.png")  # no depth at all
    with pytest.raises(SceneError, match=r"cannot link frames 4 \(.*00004.png\) and 5 \(.*00005.png\)"):
        estimate_poses(read_unposed_frames(broken), "odometry")


def test_sfm_that_registers_too_few_frames_is_refused_and_fuse_writes_nothing(box_walk, tmp_path, capsys):
    """Flat-coloured walls give SIFT almost nothing: SfM registers too few frames, and says how many."""
    from benchmark.cli import main

    args = ["scenes", "fuse", str(box_walk), "--name", "twin", "--estimate-poses", "sfm", "--data-root", str(tmp_path)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()  # the frame reader's progress bar, then one line of error
    assert err.count("error:") == 1 and err.splitlines()[-1].startswith("error: SfM registered"), err
    assert "of 8 frames" in err
    assert not (tmp_path / "scenes" / "twin").exists()


@pytest.mark.slow
def test_odometry_poses_of_a_textured_walk_meet_the_targets(tmp_path):
    """40 frames walked through a 3-room Gibson-scale home: ATE <= 5 cm, the twin's free cells agree >= 90 %;
    then ``scenes fuse --estimate-poses`` makes a bundle of the same folder."""
    from benchmark.cli import main
    from scene_import.gibson_homes import build_gibson_bundle

    home = build_gibson_bundle("gibson-quantico", 0, data_root=tmp_path, rooms=3)
    truth = write_walkthrough(home, tmp_path / "walk", frames=40, width=128, height=128, step=0.1)
    frames = read_unposed_frames(tmp_path / "walk")
    score = score_method(home, frames, truth, "odometry")
    assert score.registered == 40 and score.ate_rmse <= 0.05 and score.agreement >= 0.90, score
    args = ["scenes", "fuse", str(tmp_path / "walk"), "--name", "walk-twin", "--estimate-poses", "--texture-size", "0"]
    assert main(args + ["--data-root", str(tmp_path)]) == 0
    twin = tmp_path / "scenes" / "walk-twin"
    assert (twin / "scene.json").is_file()
