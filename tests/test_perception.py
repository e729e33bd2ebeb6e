"""Twin-VAE tests on a real dataset rendered with SAPIEN from a procedural home (32 px, 20 points).

Checks: the loss falls by at least half; held-out reconstructions beat the mean image; the same view gives
the same mu and different z; views 10 deg apart are closer in latent space than views in different rooms;
datasets resume and refuse other scenes, resolutions and corrupt shards; checkpoints refuse other presets;
NaN loss stops training and leaves the last checkpoint whole; fine-tuning; the CLI; perf rows.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch

from agents.perception import (
    CheckpointError,
    DatasetError,
    PerceptionError,
    TrainingError,
    TwinEncoder,
    ViewSet,
    collect,
    dataset_dir,
    load_views,
    make_config,
    read_vae_checkpoint,
    train_vae,
    vae_path,
)
from agents.perception.perf import encoder_perf_rows
from scene_import import build_procedural, sha256_file
from scene_import.sapien_scene import BundleViewer

TINY = {
    "preset": "tiny32",
    "width": 32,
    "channels": (16, 32, 64),
    "kl_weight": 0.02,
    "lr": 2e-3,
    "checkpoint_every": 100,
}
POINTS = 20
ITERATIONS = 200


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    root = tmp_path_factory.mktemp("data")
    return build_procedural("quantico", 0, data_root=root)


@pytest.fixture(scope="module")
def viewer(home):
    """Held for the whole module: SAPIEN keeps its render device (and compiled shaders) while a scene lives."""
    return BundleViewer(home, 32, 32)


@pytest.fixture(scope="module")
def trained(home, viewer):
    """A 32 px dataset (20 points x 36 views) and a twin VAE trained on it for 200 iterations."""
    collect(home, 32, POINTS, seed=0, progress=False)
    views = load_views(home, 32)
    result = train_vae(home, make_config("cpu", iterations=ITERATIONS, **TINY), views=views, progress=False)
    return views, result


def room_anchor(home, k: int) -> np.ndarray:
    """A free point near the centre of room ``k`` (largest island)."""
    x0, y0, x1, y1 = home.meta["layout"]["rooms"][k]["bounds"]
    nav = home.navmap
    cells = np.argwhere(nav.islands == nav.largest_island)
    xy = nav.cell_to_world(cells)
    inside = (xy[:, 0] > x0 + 0.5) & (xy[:, 0] < x1 - 0.5) & (xy[:, 1] > y0 + 0.5) & (xy[:, 1] < y1 - 0.5)
    assert inside.any(), f"room {k} has no free cell away from its walls"
    xy = xy[inside]
    return xy[np.argmin(np.linalg.norm(xy - [(x0 + x1) / 2, (y0 + y1) / 2], axis=1))]


def render(viewer, poses: list[tuple[np.ndarray, float]]) -> tuple[np.ndarray, np.ndarray]:
    frames = [viewer.view(xy, yaw) for xy, yaw in poses]
    return np.stack([f.rgb for f in frames]), np.stack([f.depth for f in frames])


def test_dataset_content(home, trained):
    views, _ = trained
    manifest = json.loads((dataset_dir(home, 32) / "manifest.json").read_text())
    assert manifest["scene_sha256"] == home.sha256 and manifest["width"] == 32 and manifest["seed"] == 0
    assert len(views) == POINTS * 36 and views.rgb.shape == (POINTS * 36, 32, 32, 3)
    assert views.rgb.dtype == np.uint8 and views.depth.dtype == np.float32
    assert np.all(np.diff(views.yaw[:36]) > 0) and np.allclose(np.diff(views.yaw[:36]), np.deg2rad(10), atol=1e-5)
    assert np.all(home.navmap.is_free(views.xy))
    assert 0.1 < views.depth.min() and views.depth.max() <= 10.0 and views.rgb.std() > 10  # real content
    train, held = views.split()
    assert set(held.point) == {9, 19} and not set(train.point) & set(held.point)


def test_loss_falls_by_half(trained):
    _, result = trained
    first, last = np.mean(result.losses[:5]), np.mean(result.losses[-5:])
    assert np.all(np.isfinite(result.losses)) and last <= 0.5 * first, (first, last)


def test_held_out_beats_mean_image(trained):
    _, result = trained
    h = result.held_out
    assert h["rgb_mse"] < h["rgb_mean_image_mse"], h
    assert h["depth_mse"] < h["depth_mean_image_mse"], h


def test_checkpoint_grid_and_logs(home, trained):
    _, result = trained
    assert result.checkpoint == vae_path(home, "tiny32") and result.checkpoint.is_file()
    _, cfg, info = read_vae_checkpoint(result.checkpoint)
    assert cfg.preset == "tiny32" and cfg.scene_sha256 == home.sha256 and info["iteration"] == ITERATIONS
    assert result.grid.is_file() and result.grid.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert any(result.log_dir.glob("events.out.tfevents.*"))


def test_same_view_same_mu_different_z(home, trained, viewer):
    enc = TwinEncoder.load(trained[1].checkpoint, seed=1)
    assert enc.nz == 128 and enc.config.width == 32 and enc.config["use_mu"] is False
    rgb, depth = render(viewer, [(room_anchor(home, 0), 0.3)] * 2)
    mu_a, mu_b = enc.encode(rgb, depth, use_mu=True), enc.encode(rgb, depth, use_mu=True)
    assert torch.equal(mu_a[0], mu_b[0]) and torch.equal(mu_a[1], mu_b[1])
    assert torch.equal(mu_a[0][0], mu_a[0][1])  # the two rendered frames are identical
    z_a, z_b = enc.encode(rgb, depth), enc.encode(rgb, depth)
    assert z_a[0].shape == (2, 128) and z_a[1].shape == (2, 128)
    assert not torch.equal(z_a[0], z_b[0]) and not torch.equal(z_a[1], z_b[1])
    assert not torch.equal(z_a[0][0], z_a[0][1])


def test_neighbouring_views_closer_than_other_rooms(home, trained, viewer):
    enc = TwinEncoder.load(trained[1].checkpoint)
    a, b = room_anchor(home, 0), room_anchor(home, len(home.meta["layout"]["rooms"]) - 1)
    yaws = np.deg2rad(np.arange(0, 360, 30))
    poses = [(a, y) for y in yaws] + [(a, y + np.deg2rad(10)) for y in yaws] + [(b, y) for y in yaws]
    mu_rgb, mu_depth = enc.encode(*render(viewer, poses), use_mu=True)
    mu = torch.cat([mu_rgb, mu_depth], 1).reshape(3, len(yaws), -1)
    near = (mu[0] - mu[1]).norm(dim=1)
    far = torch.cdist(mu[0], mu[2])
    assert near.mean() < far.mean(), (near.mean(), far.mean())
    assert (near[:, None] < far).float().mean() > 0.8


def test_encoder_inputs(trained, viewer, home):
    enc = TwinEncoder.load(trained[1].checkpoint, use_mu=True)
    rgb, depth = render(viewer, [(room_anchor(home, 0), 0.0)])
    big_rgb = np.repeat(np.repeat(rgb, 2, axis=1), 2, axis=2)  # a 64 px frame is resized to the preset's 32
    big_depth = np.repeat(np.repeat(depth, 2, axis=1), 2, axis=2)
    z_small, z_big = enc.encode(rgb, depth)[0], enc.encode(big_rgb, big_depth)[0]
    assert torch.allclose(z_small, z_big, atol=1e-4)
    assert torch.equal(enc.encode(torch.from_numpy(rgb), torch.from_numpy(depth))[0], z_small)
    with pytest.raises(PerceptionError, match="uint8"):
        enc.encode(rgb.astype(np.float32), depth)
    with pytest.raises(PerceptionError, match="expects rgb"):
        enc.encode(rgb[0], depth[0])


def test_checkpoint_of_another_preset(home, trained, tmp_path):
    ckpt = trained[1].checkpoint
    with pytest.raises(CheckpointError, match="preset 'tiny32'.*does not match preset 'cpu'"):
        TwinEncoder.load(ckpt, preset="cpu")
    other = make_config("cpu", width=32, channels=(8, 16, 32), iterations=1)
    with pytest.raises(CheckpointError, match="does not match"):
        train_vae(home, other, views=trained[0], init=ckpt, out=tmp_path / "x.safetensors", progress=False)
    with pytest.raises(DatasetError, match="views are 32x32 px, preset 'cpu' needs 64x64"):
        train_vae(home, make_config("cpu"), views=trained[0], out=tmp_path / "y.safetensors", progress=False)
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(ckpt.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="bad.safetensors"):
        TwinEncoder.load(bad)
    with pytest.raises(CheckpointError, match="not found"):
        TwinEncoder.load(tmp_path / "missing.safetensors")


def test_fine_tune_from_checkpoint(home, trained, tmp_path):
    views, result = trained
    cfg = make_config("cpu", iterations=3, **TINY)
    tuned = train_vae(
        home, cfg, views=views, init=result.checkpoint, out=tmp_path / "tuned.safetensors", progress=False
    )
    assert tuned.losses[0] < 0.5 * result.losses[0]  # starts where the other run ended, not from scratch
    info = read_vae_checkpoint(tuned.checkpoint)[2]
    assert info["init"] == "/".join(result.checkpoint.parts[-3:])  # SCENE/vae/FILE: no machine's path
    assert info["init_sha256"] == sha256_file(result.checkpoint)


def test_nan_loss_keeps_last_checkpoint(home, trained, tmp_path):
    views, result = trained
    out = tmp_path / "nan.safetensors"
    shutil.copy(result.checkpoint, out)
    before = sha256_file(out)
    bad = ViewSet(views.rgb, np.full_like(views.depth, np.nan), views.xy, views.yaw, views.point)
    with pytest.raises(TrainingError, match="loss became nan at iteration 1"):
        train_vae(home, make_config("cpu", iterations=5, **TINY), views=bad, out=out, progress=False)
    assert sha256_file(out) == before
    TwinEncoder.load(out)


def test_dataset_resume_and_bad_input(home):
    folder = collect(home, 16, 10, seed=3, shard_points=5, progress=False)
    shards = sorted(folder.glob("shard_*.npz"))
    assert len(shards) == 2
    stamps = [s.stat().st_mtime_ns for s in shards]
    collect(home, 16, 10, seed=3, shard_points=5, progress=False)
    assert [s.stat().st_mtime_ns for s in shards] == stamps  # complete shards are kept

    shards[1].write_bytes(shards[1].read_bytes()[:-100])
    with pytest.raises(DatasetError, match="shard_00001.npz: corrupt shard"):
        load_views(home, 16)
    collect(home, 16, 10, seed=3, shard_points=5, progress=False)  # resumes: re-renders the broken shard only
    assert shards[0].stat().st_mtime_ns == stamps[0] and len(load_views(home, 16)) == 360

    manifest_path = folder / "manifest.json"
    good = manifest_path.read_text()
    manifest_path.write_text(good.replace(home.sha256, "0" * 64))
    with pytest.raises(DatasetError, match="another scene"):
        load_views(home, 16)
    with pytest.raises(DatasetError, match="another scene"):
        collect(home, 16, 10, seed=3, shard_points=5, progress=False)
    manifest_path.write_text(good.replace('"width": 16', '"width": 24'))
    with pytest.raises(DatasetError, match="24x16 px, not 16x16"):
        load_views(home, 16)
    manifest_path.write_text(good)
    with pytest.raises(DatasetError, match="seed 3, not 4"):
        collect(home, 16, 10, seed=4, shard_points=5, progress=False)
    with pytest.raises(DatasetError, match="no 48px view dataset"):
        load_views(home, 48)


def test_cli_collect_and_train(home, capsys):
    from benchmark.cli import main

    root = str(home.path.parent.parent)
    assert main(["vae", "collect", "--scene", home.name, "--points", "10", "--data-root", root]) == 0
    assert main(["vae", "--data-root", root, "train", "--scene", home.name, "--iterations", "2"]) == 0
    out = capsys.readouterr().out
    assert "held-out MSE per pixel" in out and vae_path(home, "cpu").is_file()
    assert TwinEncoder.load(vae_path(home, "cpu"), preset="cpu").config.width == 64
    assert main(["vae", "train", "--scene", home.name, "--data-root", root, "--preset", "paper"]) == 2
    assert "no 192px view dataset" in capsys.readouterr().err


def test_perf_rows():
    rows = encoder_perf_rows("cpu", batches=(16,), min_seconds=0.05)
    assert [r["unit"] for r in rows] == ["images/s", "images/s", "pairs/s"]
    assert all(r["value"] > 0 and r["size"] == "64x64 batch 16" for r in rows)
    assert rows[2]["value"] < min(rows[0]["value"], rows[1]["value"])


class Interrupted(Exception):
    """Stands for a kill in the middle of training."""


def test_killed_training_resumes_to_the_same_weights(home, trained, tmp_path, monkeypatch):
    """Until training ends the checkpoint path stays empty (its state to resume from lies beside it); started
    again, it resumes there and ends with the weights and losses of a run never interrupted."""
    from agents.perception import train as train_module
    from agents.perception.resume import resume_path

    views = trained[0]
    cfg = make_config("cpu", **{**TINY, "iterations": 6, "checkpoint_every": 3})
    whole = train_vae(home, cfg, views=views, out=tmp_path / "whole.safetensors", progress=False)

    out = tmp_path / "killed.safetensors"
    real, calls = train_module.twin_loss, []

    def dies_at_iteration_5(*args, **kwargs):
        calls.append(1)
        if len(calls) == 5:
            raise Interrupted
        return real(*args, **kwargs)

    monkeypatch.setattr(train_module, "twin_loss", dies_at_iteration_5)
    with pytest.raises(Interrupted):
        train_vae(home, cfg, views=views, out=out, progress=False)
    assert not out.exists() and resume_path(out).is_file()  # no half-trained model where a trained one belongs
    monkeypatch.setattr(train_module, "twin_loss", real)

    resumed = train_vae(home, cfg, views=views, out=out, progress=False)
    assert not resume_path(out).exists()
    assert resumed.losses == whole.losses and len(resumed.losses) == 6
    got, want = read_vae_checkpoint(out)[0], read_vae_checkpoint(whole.checkpoint)[0]
    assert all(torch.equal(got[k], want[k]) for k in want)

    other = make_config("cpu", **{**TINY, "iterations": 6, "checkpoint_every": 3, "lr": 1e-3})
    monkeypatch.setattr(train_module, "twin_loss", dies_at_iteration_5)
    calls.clear()
    with pytest.raises(Interrupted):
        train_vae(home, other, views=views, out=tmp_path / "third.safetensors", progress=False)
    monkeypatch.setattr(train_module, "twin_loss", real)
    fresh = train_vae(home, cfg, views=views, out=tmp_path / "third.safetensors", progress=False)
    assert fresh.losses == whole.losses  # a state saved for other settings is not resumed


def test_checkpoint_of_an_interrupted_training_is_refused(home, trained, tmp_path):
    """A VAE file written mid-training (before training state was kept apart) is refused by the loader, and a
    run trains it again instead of reading it."""
    from agents.perception import TwinVAE, save_checkpoint
    from benchmark.run_vae import needs_training

    cfg = make_config("cpu", **{**TINY, "iterations": 600})
    stale = tmp_path / "stale.safetensors"
    save_checkpoint(stale, TwinVAE(cfg), {"scene": home.name, "iteration": 200})
    with pytest.raises(CheckpointError, match="stopped at iteration 200 of 600"):
        TwinEncoder.load(stale)
    assert needs_training(stale, rebuild=False)
    assert not needs_training(trained[1].checkpoint, rebuild=False)
    assert needs_training(tmp_path / "missing.safetensors", rebuild=False)


def test_a_vae_no_better_than_the_mean_image_is_named(trained, home, tmp_path):
    """At training, and again for each run that reads it afterwards (``run_vae.warn_unlearnt``)."""
    from agents.perception import TwinVAE, save_checkpoint
    from agents.perception.train import unlearnt
    from benchmark.run_vae import warn_unlearnt

    assert unlearnt(trained[1].held_out, 600) == []  # the trained one learnt both parts
    bad = {"rgb_mse": 0.007, "rgb_mean_image_mse": 0.017, "depth_mse": 0.0164, "depth_mean_image_mse": 0.0133}
    (line,) = unlearnt(bad, 600)
    assert "depth error 0.0164 is no better than the mean image's 0.0133 after 600 iterations" in line
    assert warn_unlearnt(trained[1].checkpoint) == []
    cfg = make_config("cpu", **{**TINY, "iterations": 600})
    stuck = tmp_path / "stuck.safetensors"
    save_checkpoint(stuck, TwinVAE(cfg), {"scene": home.name, "iteration": 600, "held_out": bad})
    (warned,) = warn_unlearnt(stuck)
    assert warned.startswith(f"warning: VAE {stuck}: its held-out depth error 0.0164") and "600 iterations" in warned


def test_a_fine_tuned_vae_names_its_source_under_the_data_root_only(tmp_path):
    from agents.perception.train import source_info

    for rel in ("scenes/home-0/vae/cpu.safetensors", "vaes/cpu-home-0-3.safetensors"):
        path = tmp_path / "my-data-root" / rel
        path.parent.mkdir(parents=True)
        path.write_bytes(b"weights")
        info = source_info(path)
        assert info["init"] == rel.removeprefix("scenes/") and info["init_sha256"] == sha256_file(path)
    assert source_info(None) == {"init": None}
