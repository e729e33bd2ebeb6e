"""RGB-D sequence readers: each format written from real SAPIEN renders and read back, fusion end to end, and
bad input (missing or mismatched frames, unreadable pose lines, unknown depth scale, too little floor)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from benchmark.cli import main as cli_main
from scene_import import SceneError
from scene_import.compare import free_cell_agreement
from scene_import.sequences import ReadOptions, detect_format, read_frames
from scene_import.sequences.checks import FrameFiles, subsample
from scene_import.sequences.writers import RenderedFrame
from tests.scan_fixtures import scan_frames, scan_home, scan_root, written  # noqa: F401

FORMATS = ["colmap", "tum", "7scenes", "redwood", "plain"]
ALL = ReadOptions(every=1)


def written_order(fmt: str, n: int) -> list[int]:
    """Which written frame each read frame is: 7-Scenes deals frames to seq-01, seq-02 in turn."""
    return [*range(0, n, 2), *range(1, n, 2)] if fmt == "7scenes" else list(range(n))


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_format_reads_back_the_frames_written(fmt, scan_frames, tmp_path):  # noqa: F811
    color_scale = 2 if fmt == "plain" else 1  # plain: a colour camera at twice the depth's resolution
    folder = written(scan_frames, tmp_path / fmt, fmt, color_scale=color_scale)
    assert detect_format(folder) == fmt
    frames = read_frames(folder, options=ALL)
    assert len(frames) == len(scan_frames)
    for frame, k in zip(frames, written_order(fmt, len(scan_frames)), strict=True):
        src = scan_frames[k]
        assert (frame.width, frame.height) == (src.depth.shape[1], src.depth.shape[0])
        np.testing.assert_allclose(frame.pose, src.pose, atol=1e-5)
        np.testing.assert_allclose(frame.K, src.K, atol=1e-6)
        np.testing.assert_allclose(frame.depth_m(), src.depth, atol=0.6 / frame.depth_scale)
        rgb_error = np.abs(frame.rgb().astype(float) - src.rgb).mean()
        assert rgb_error < (3.0 if color_scale > 1 else 1e-9), rgb_error
    assert frames[0].depth_scale == (5000.0 if fmt == "tum" else 1000.0)


def test_still_frames_are_dropped_by_the_keyframe_rule(scan_frames, tmp_path):  # noqa: F811
    """Each view held for three frames: the motion rule keeps one of each, --every N every N-th."""
    held = [f for f in scan_frames[:12] for _ in range(3)]
    folder = written(held, tmp_path / "held", "tum")
    assert len(read_frames(folder, options=ALL)) == 36
    assert len(read_frames(folder)) == 12
    assert len(read_frames(folder, options=ReadOptions(every=4))) == 9


def test_keyframe_rule_thresholds():
    def step(k: int, dx: float = 0.0, deg: float = 0.0) -> FrameFiles:
        pose = np.eye(4)
        a = np.radians(deg * k)
        pose[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
        pose[0, 3] = dx * k
        return FrameFiles(str(k), Path("c"), Path("d"), pose)

    opts = ReadOptions()
    assert [f.name for f in subsample([step(k, dx=0.03) for k in range(13)], opts)] == ["0", "4", "8", "12"]
    assert [f.name for f in subsample([step(k, deg=3.0) for k in range(9)], opts)] == ["0", "4", "8"]
    unposed = [FrameFiles(str(k), Path("c"), Path("d")) for k in range(5)]
    assert len(subsample(unposed, opts)) == 5  # no poses: nothing to measure motion by, all frames kept


@pytest.mark.slow
def test_a_tum_sequence_fuses_into_a_twin_of_the_home(scan_home, scan_frames, scan_root, tmp_path, capsys):  # noqa: F811
    folder = written(scan_frames, tmp_path / "tum", "tum")
    argv = ["scenes", "fuse", str(folder), "--name", "tum-twin", "--voxel", "0.05", "--texture-size", "0"]
    assert cli_main([*argv, "--data-root", str(scan_root)]) == 0
    out = capsys.readouterr().out
    assert "read 72 tum frames" in out and "levelled" in out
    from scene_import import SceneBundle

    twin = SceneBundle.load("tum-twin", scan_root)
    assert twin.meta["source"]["format"] == "tum" and twin.meta["source"]["frames"] == 72
    assert free_cell_agreement(scan_home, twin) >= 0.90
    assert abs(twin.navmap.area_m2 - scan_home.navmap.area_m2) / scan_home.navmap.area_m2 < 0.10
    assert abs(twin.meta["floor_z"]) < 0.03


# ---- bad input: one line naming the file and line, or the frame; nothing written ----


def edit_line(path: Path, number: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[number - 1] = text
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture
def few(scan_frames) -> list[RenderedFrame]:  # noqa: F811
    return scan_frames[:6]


def test_unreadable_pose_lines_name_file_and_line(few, tmp_path):
    tum = written(few, tmp_path / "tum", "tum")
    edit_line(tum / "groundtruth.txt", 3, "1305031102.0300 0.1 0.2 oops 0 0 0 1")
    with pytest.raises(SceneError, match=r"groundtruth.txt:3: unreadable pose line"):
        read_frames(tum)
    plain = written(few, tmp_path / "plain", "plain")
    edit_line(plain / "poses.txt", 2, "1 0 0 0 0 1 0 0 0 1")
    with pytest.raises(SceneError, match=r"poses.txt:2: 10 numbers, expected 16"):
        read_frames(plain)
    red = written(few, tmp_path / "red", "redwood")
    edit_line(red / "trajectory.log", 4, "0 0 2 1")  # a rotation row that is no rotation
    with pytest.raises(SceneError, match=r"trajectory.log:2: not a rigid camera pose"):
        read_frames(red)


def test_missing_and_mismatched_frames_are_named(few, tmp_path):
    seven = written(few, tmp_path / "seven", "7scenes")
    (seven / "seq-02" / "frame-000001.pose.txt").unlink()
    with pytest.raises(SceneError, match=r"seq-02/frame-000001.pose.txt: missing \(frame seq-02/frame-000001"):
        read_frames(seven)
    plain = written(few, tmp_path / "plain", "plain")
    (plain / "depth" / "00004.png").unlink()
    with pytest.raises(SceneError, match=r"depth: no image for frame 00004"):
        read_frames(plain)
    plain = written(few, tmp_path / "plain2", "plain")
    edit_line(plain / "poses.txt", 6, "")
    with pytest.raises(SceneError, match=r"poses.txt: 5 poses for 6 frames"):
        read_frames(plain)
    tum = written(few, tmp_path / "tum", "tum")
    lines = (tum / "depth.txt").read_text().splitlines()
    shifted = [f"{float(ln.split()[0]) + 0.5:.6f} {ln.split()[1]}" for ln in lines[1:]]
    (tum / "depth.txt").write_text("\n".join(shifted) + "\n")
    with pytest.raises(SceneError, match=r"rgb.txt and .*depth.txt: only 0 of 6 stamps .*mismatched frames"):
        read_frames(tum)
    red = written(few, tmp_path / "red", "redwood")
    Image.fromarray(np.full((20, 30), 1500, np.uint16)).save(red / "depth" / "000003.png")
    with pytest.raises(
        SceneError, match=r"000003.png: frame 000003's depth image is 30x20 px, frame 000000's is 48x48"
    ):
        read_frames(red)


def test_unknown_depth_scale_intrinsics_and_frame_count(few, tmp_path):
    plain = written(few, tmp_path / "plain", "plain")
    with pytest.raises(SceneError, match=r"depth in an unknown scale: frame 00000's median .* pass --depth-scale 1000"):
        read_frames(plain, options=ReadOptions(depth_scale=1.0))
    tum = written(few, tmp_path / "tum", "tum")
    (tum / "camera.yaml").unlink()
    with pytest.raises(SceneError, match=r"no camera intrinsics found .*--fx --fy --cx --cy"):
        read_frames(tum)
    K = few[0].K
    frames = read_frames(tum, options=ReadOptions(fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2]))
    np.testing.assert_allclose(frames[0].K, K)
    short = written(few[:2], tmp_path / "short", "7scenes")
    with pytest.raises(SceneError, match=r"2 frame\(s\), a scan needs at least 3"):
        read_frames(short)
    with pytest.raises(SceneError, match=r"not a known RGB-D sequence .*tum: rgb.txt"):
        read_frames(tmp_path)


def test_cli_bad_sequence_is_one_line_and_writes_nothing(few, tmp_path, capsys):
    tum = written(few, tmp_path / "tum", "tum")
    edit_line(tum / "groundtruth.txt", 4, "1305031102.0636 0 0 0 0 0 0 0.5")
    root = tmp_path / "data"
    assert cli_main(["scenes", "fuse", str(tum), "--name", "x", "--data-root", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]  # the lines before it are progress bars
    assert err.startswith("error: ") and err.endswith("groundtruth.txt:4: quaternion qx qy qz qw has norm 0.500, not 1")
    assert not (root / "scenes" / "x").exists()


def test_a_scan_of_too_little_floor_is_refused_with_the_area(scan_frames, tmp_path, capsys):  # noqa: F811
    """Four downward views from one spot, depth kept only in the middle of each image: a patch of floor."""
    middle = np.zeros(scan_frames[0].depth.shape, bool)
    middle[18:30, 18:30] = True
    patch = [RenderedFrame(f.rgb, np.where(middle, f.depth, 0.0), f.K, f.pose) for f in scan_frames[1:8:2]]
    folder = written(patch, tmp_path / "patch", "plain")
    root = tmp_path / "data"
    argv = ["scenes", "fuse", str(folder), "--name", "patch", "--texture-size", "0", "--data-root", str(root)]
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    found = re.search(r"too little floor to navigate: its largest navigable area is (\d+\.\d+) m\^2", err)
    assert found and 0.0 < float(found.group(1)) < 2.0 and "a scan needs 2 m^2" in err, err
    assert not (root / "scenes" / "patch").exists()
    shutil.rmtree(folder)
