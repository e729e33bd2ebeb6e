"""Operator mistakes and broken environments: each is the command, its exit code,
its one-line message and the files and store rows after it.

Real evaluations in the spawned child (blind baselines on a 3-episode benchmark added on an imported two-room
mesh, no rendering); a real latent cache rendered with SAPIEN; a real SIGKILL of a process whose evaluator child
must die with it.
"""

from __future__ import annotations

import errno
import importlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from agents.perception import TwinEncoder, TwinVAE, make_config, save_checkpoint
from agents.perception.latent_cache import LatentCacheMismatch, cache_dir, open_cache
from agents.perception.lattice import LatticeSpec
from astarnav_core.atomic import atomic_file
from astarnav_core.diskfull import DiskFull
from astarnav_core.seeds import SeedError
from benchmark.cli import main as cli_main
from leaderboard import EvalLimits, EvalResult, LeaderboardError, Manifest, Store, submit
from leaderboard.pending import FinishedEvaluation, pending_dir, save_pending
from leaderboard.privileged import baseline_manifest, check_privileged
from leaderboard.store import METRICS
from scene_import import SceneBundle, import_mesh
from tests.policy_fixtures import policy_checkpoint
from tests.scene_fixtures import two_rooms

BENCH = "lab-v1"
SCENE = "lab"
submit_module = importlib.import_module("leaderboard.submit")  # the module (the package's `submit` is the function)


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    """A data root ``D`` holding a scene ``lab`` and a 3-episode benchmark added on it from the CLI."""
    root = tmp_path_factory.mktemp("ops")
    two_rooms(door_width=0.9).export(root / "lab.glb")
    import_mesh(root / "lab.glb", SCENE, data_root=root)
    assert cli_main(["leaderboard", "add", BENCH, "--scene", SCENE, "--episodes", "3", "--data-root", str(root)]) == 0
    return root


def rows(root: Path) -> tuple[list[str], list[str]]:
    """Names of the submissions and of the failures on the store."""
    with Store.open(root, readonly=True) as store:  # a reader: works while another process holds the write lock
        return [s["name"] for s in store.submissions()], [f["name"] for f in store.failures()]


def manifest_folder(folder: Path, **fields) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    Manifest(**{"sensor_width": 32, "sensor_height": 32, **fields}).save(folder / "manifest.json")
    return folder


def one_line(text: str) -> str:
    """The one line of an error message (a progress bar before it aside), asserting there is no traceback."""
    lines = [line for line in text.strip().splitlines() if line.strip() and "it/s]" not in line and "ep/s]" not in line]
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


# case 5 -------------------------------------------------------------------------------------------------------------
def test_a_hand_made_oracle_under_a_users_name_is_refused(root, tmp_path, capsys):
    forged = manifest_folder(
        tmp_path / "forged", agent_kind="oracle", training_steps=2_500_000, curriculum="swp10", preset="cpu"
    )
    before = rows(root)
    code = cli_main(["submit", str(forged), "--name", "my-agent", "--benchmark", BENCH, "--data-root", str(root)])
    err = one_line(capsys.readouterr().err)
    assert code == 2
    assert "privileged" in err and "'oracle-astar'" in err and "name 'my-agent'" in err and "2500000" in err
    assert rows(root) == before  # no entry and no failure under the user's name


def test_the_built_in_oracle_baseline_is_accepted_as_itself_only():
    check_privileged(baseline_manifest("oracle", seed=3, sensor_size=32), "oracle-astar")
    check_privileged(baseline_manifest("oracle", episodes=50), "oracle-astar-50ep")
    check_privileged(baseline_manifest("random"), "anything")  # random reads nothing privileged
    with pytest.raises(LeaderboardError, match="name 'oracle-astar'"):
        check_privileged(baseline_manifest("oracle", episodes=50), "oracle-astar")
    claims = baseline_manifest("oracle")
    claims.training_steps = 10
    with pytest.raises(LeaderboardError, match="training_steps 10"):
        check_privileged(claims, "oracle-astar")


# case 10 ------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("verb", "option", "value"),
    [
        ("submit", "--seed", "-1"),
        ("submit", "--seed", "99999999999999999999"),
        ("submit", "--timeout", "1e-9"),
        ("submit", "--episode-timeout", "0.001"),
        ("submit", "--videos", "-1"),
        ("eval", "--seed", "-1"),
        ("eval", "--timeout", "1e-9"),
    ],
)
def test_operator_options_are_refused_before_an_evaluation_starts(root, tmp_path, capsys, verb, option, value):
    target = manifest_folder(tmp_path / "random", agent_kind="random")
    name = ["--name", "op-test"] if verb == "submit" else []
    before = rows(root)
    with pytest.raises(SystemExit) as exit_:
        cli_main([verb, str(target), *name, "--benchmark", BENCH, option, value, "--data-root", str(root)])
    assert exit_.value.code == 2
    assert f"argument {option}" in capsys.readouterr().err
    assert rows(root) == before  # nothing blamed on the agent


def test_the_library_refuses_the_same_options(root, tmp_path):
    target = manifest_folder(tmp_path / "random", agent_kind="random")
    with pytest.raises(SeedError, match="0..4294967295"):
        submit(target, "op-lib", BENCH, root, seed=-1)
    with pytest.raises(LeaderboardError, match="at least 10 s"):
        EvalLimits(total_s=1e-9)
    assert "op-lib" not in rows(root)[1]


@pytest.mark.slow
def test_a_total_limit_that_runs_out_before_the_agent_is_ready_is_the_operators(tmp_path):
    from leaderboard.evaluate import LimitTooShort
    from tests.ops_stubs import evaluate_sleeper

    limits = EvalLimits(total_s=EvalLimits.MIN_TOTAL_S, startup_s=600, progress=False)
    with pytest.raises(LimitTooShort, match="ran out before the env and agent were ready"):
        evaluate_sleeper(str(tmp_path / "child.pid"), limits)


# case 11 ------------------------------------------------------------------------------------------------------------
def test_a_finished_evaluation_survives_a_locked_database(root, tmp_path, capsys, monkeypatch):
    target = manifest_folder(tmp_path / "random", agent_kind="random", seed=11)
    locker = sqlite3.connect(Store.open(root).path, isolation_level=None)
    real_evaluate = submit_module.evaluate

    def evaluate_then_lock(*args, **kwargs):
        result = real_evaluate(*args, **kwargs)
        locker.execute("BEGIN IMMEDIATE")  # another process holds the write lock when the result is recorded
        return result

    monkeypatch.setattr(submit_module, "evaluate", evaluate_then_lock)
    monkeypatch.setattr(submit_module, "RECORD_BUSY_S", 0.2)
    args = ["submit", str(target), "--name", "locked-out", "--benchmark", BENCH, "--videos", "0"]
    try:
        code = cli_main([*args, "--data-root", str(root)])
        out = capsys.readouterr().out
        assert code == 1 and "database is locked" in out and "next `benchmark submit` or `benchmark leaderboard`" in out
        kept = list(pending_dir(root).glob("*.json"))
        assert len(kept) == 1 and json.loads(kept[0].read_text())["result"]["ok"] is True
        assert str(kept[0]) in out
        assert "locked-out" not in rows(root)[0]  # readers still work; nothing recorded yet
    finally:
        locker.rollback()
        locker.close()
    assert cli_main(["leaderboard", "--benchmark", BENCH, "--data-root", str(root)]) == 0
    out = capsys.readouterr().out
    assert "recorded the pending result" in out and "locked-out: ranked" in out
    assert list(pending_dir(root).glob("*.json")) == []
    with Store.open(root) as store:
        entry = next(s for s in store.submissions(BENCH) if s["name"] == "locked-out")
        assert len(store.episodes(entry["id"])) == 3


def test_a_pending_result_that_cannot_be_recorded_is_kept_as_refused(tmp_path, capsys):
    with Store.open(tmp_path) as store:
        db = str(store.path)
    episodes = [{m: 1.0 for m in METRICS}]
    done = FinishedEvaluation(
        "late", "a" * 64, "gone-v1", "b" * 64, {"agent_kind": "random"}, EvalResult(episodes), db=db
    )
    kept = save_pending(done, tmp_path)
    assert cli_main(["leaderboard", "--data-root", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "cannot be recorded" in out and "unknown benchmark 'gone-v1'" in out
    assert not kept.exists() and kept.with_name(kept.name + ".refused").is_file()
    assert cli_main(["leaderboard", "--data-root", str(tmp_path)]) == 0
    assert "pending" not in capsys.readouterr().out  # reported once, never retried, never deleted


# case 13 ------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--preset", "smoke", "--name", "r"],
        ["scenes", "build", "--family", "quantico", "--seed", "0"],
        ["scenes", "list"],
        ["leaderboard"],
    ],
)
def test_a_data_root_that_is_a_file_is_one_line_error(tmp_path, capsys, argv):
    root = tmp_path / "data"
    root.write_text("not a folder")
    assert cli_main([*argv, "--data-root", str(root)]) == 2
    captured = capsys.readouterr()
    err = one_line(captured.err)
    assert f"data root {root} is a file" in err and "--data-root DIR" in err
    assert "no scenes" not in captured.out and "no leaderboard yet" not in captured.out
    assert root.read_text() == "not a folder"


@pytest.mark.parametrize(
    "argv", [["run", "--preset", "smoke", "--name", "r"], ["scenes", "build", "--family", "quantico", "--seed", "0"]]
)
def test_a_read_only_data_root_is_one_line_error(tmp_path, capsys, monkeypatch, argv):
    root = tmp_path / "data"
    root.mkdir()
    real_access = os.access
    # the tests run as root, for whom permission bits do not deny writes: access(2) answers as on a read-only mount
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == root else real_access(p, mode))
    assert cli_main([*argv, "--data-root", str(root)]) == 2
    err = one_line(capsys.readouterr().err)
    assert f"data root {root} is not writable" in err
    assert list(root.iterdir()) == []


# cases 17 and 18 ----------------------------------------------------------------------------------------------------
def policy_folder(folder: Path, nz: int) -> Path:
    """A run folder: a 32 px VAE with latent size ``nz`` and a policy that takes 2 x 128 + 4 inputs."""
    folder.mkdir(parents=True, exist_ok=True)
    save_checkpoint(folder / "vae.safetensors", TwinVAE(make_config("cpu", width=32, nz=nz)))
    policy_checkpoint(folder / "model.pt", obs_dim=2 * 128 + 4)
    return manifest_folder(folder, agent_kind="policy", vae="vae.safetensors", checkpoint="model.pt")


def test_a_truncated_checkpoint_is_one_line_error_naming_it(root, tmp_path, capsys):
    run = policy_folder(tmp_path / "run", nz=128)
    ckpt = run / "model.pt"
    ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])
    before = rows(root)
    for verb in (["eval"], ["submit", "--name", "cut"]):
        assert cli_main([verb[0], str(run), *verb[1:], "--benchmark", BENCH, "--data-root", str(root)]) == 2
        err = one_line(capsys.readouterr().err)
        assert str(ckpt) in err and "truncated or damaged" in err
    assert rows(root) == before


def test_a_vae_of_another_latent_size_is_refused_before_evaluating_naming_both(root, tmp_path, capsys, monkeypatch):
    run = policy_folder(tmp_path / "run", nz=32)

    def no_child(self):
        raise AssertionError("an evaluation child was started")

    monkeypatch.setattr("multiprocessing.context.SpawnProcess.start", no_child)
    before = rows(root)
    for verb in (["eval"], ["submit", "--name", "small-vae"]):
        assert cli_main([verb[0], str(run), *verb[1:], "--benchmark", BENCH, "--data-root", str(root)]) == 2
        err = one_line(capsys.readouterr().err)
        assert "takes 260 inputs" in err and "Nz 32" in err and "Nz 128" in err and "vae.safetensors" in err
    assert rows(root) == before  # no evaluation child was started, no row


# case 19 ------------------------------------------------------------------------------------------------------------
def test_a_latent_cache_zeroed_in_place_is_refused_naming_the_file(root, one_torch_thread, monkeypatch):
    bundle = SceneBundle.load(SCENE, root)
    vae = bundle.path / "vae" / "ops.safetensors"
    torch.manual_seed(0)
    save_checkpoint(vae, TwinVAE(make_config("cpu", width=32)))
    encoder = TwinEncoder.load(vae, use_mu=True)
    spec = LatticeSpec(spacing=1.0)
    cache = open_cache(bundle, vae, encoder, spec, progress=False)
    assert float(cache.table.float().abs().sum()) > 0
    table = cache_dir(vae) / "latents.npy"
    size, header = table.stat().st_size, table.stat().st_size - cache.nbytes
    with open(table, "r+b") as fh:  # same header, same size, data zeroed
        fh.seek(header)
        fh.write(b"\0" * cache.nbytes)
    assert table.stat().st_size == size
    for mmap in (False, True):
        with pytest.raises(LatentCacheMismatch) as refused:
            open_cache(bundle, vae, encoder, spec, progress=False, mmap=mmap)
        message = one_line(str(refused.value))
        assert str(table) in message and "corrupt" in message and "--rebuild-cache" in message
    rebuilt = open_cache(bundle, vae, encoder, spec, progress=False, rebuild=True)  # what the message says to do
    assert torch.equal(rebuilt.table, cache.table)
    assert torch.equal(open_cache(bundle, vae, encoder, spec, progress=False).table, cache.table)


# case 20 ------------------------------------------------------------------------------------------------------------
def alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie waiting to be reaped."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


def wait_for(condition, limit_s: float) -> bool:
    """Poll ``condition`` until it holds or ``limit_s`` passes (a bound on waiting for an event, not a speed test)."""
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.2)
    return condition()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_evaluator_child_dies_when_its_parent_is_killed(tmp_path):
    pid_file = tmp_path / "child.pid"
    parent = subprocess.Popen([sys.executable, "-m", "tests.ops_stubs", str(pid_file)], cwd=Path(__file__).parents[1])
    try:
        assert wait_for(lambda: pid_file.is_file() and pid_file.read_text(), 300), "the evaluator child never started"
        child = int(pid_file.read_text())
        assert alive(child) and child != parent.pid
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(60)
        assert wait_for(lambda: not alive(child), 60), f"evaluator child {child} outlived its killed parent"
    finally:
        if parent.poll() is None:
            parent.kill()
        if pid_file.is_file() and alive(int(pid_file.read_text())):
            os.kill(int(pid_file.read_text()), signal.SIGKILL)


# case 21 ------------------------------------------------------------------------------------------------------------
class FullDisk:
    """A file whose writes fail with ENOSPC once ``room`` bytes are written, as on a full file system."""

    def __init__(self, fh, room: int) -> None:
        self.fh, self.room = fh, room

    def write(self, data) -> int:
        self.room -= len(data)
        if self.room < 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self.fh.write(data)

    def __getattr__(self, name):
        return getattr(self.fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.fh.close()


def fill_disk(monkeypatch, room: int = 1000) -> None:
    real_fdopen = os.fdopen
    monkeypatch.setattr("astarnav_core.atomic.os.fdopen", lambda fd, mode: FullDisk(real_fdopen(fd, mode), room))


def test_a_full_disk_during_a_checkpoint_save_names_the_file(tmp_path, monkeypatch):
    ckpt = tmp_path / "checkpoints" / "model_4.pt"
    ckpt.parent.mkdir()
    ckpt.write_bytes(b"previous checkpoint")
    fill_disk(monkeypatch)
    with pytest.raises(DiskFull) as full, atomic_file(ckpt, "wb") as fh:  # what NavRunner.save does
        torch.save({"actor_state_dict": {"w": torch.zeros(10_000)}}, fh)
    message = one_line(str(full.value))
    assert message.startswith("the disk is full: cannot write") and str(ckpt) in message and "MiB free" in message
    assert isinstance(full.value.__cause__, RuntimeError)  # torch.save's "unexpected pos", from the ENOSPC
    assert ckpt.read_bytes() == b"previous checkpoint" and sorted(ckpt.parent.iterdir()) == [ckpt]


def test_a_full_disk_in_a_command_is_one_line_error(root, tmp_path, capsys, monkeypatch):
    out = tmp_path / "eps.json.gz"
    fill_disk(monkeypatch, room=10)
    argv = ["episodes", "make", "--scene", SCENE, "-n", "3", "--out", str(out), "--data-root", str(root)]
    assert cli_main(argv) == 2
    err = one_line(capsys.readouterr().err)
    assert "the disk is full" in err and str(out) in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_full_disk_the_guards_did_not_see_is_still_one_line(root, capsys, monkeypatch):
    def no_space(args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(root / "train.log"))

    monkeypatch.setattr("benchmark.commands.scenes.cmd_list", no_space)
    assert cli_main(["scenes", "list", "--data-root", str(root)]) == 2
    err = one_line(capsys.readouterr().err)
    assert "the disk is full" in err and "train.log" in err


def test_the_saved_tables_checksum_covers_every_byte():
    from agents.perception.latent_cache import CHECKSUM_CHUNK_BYTES, table_checksums

    table = np.random.default_rng(0).standard_normal((3 * CHECKSUM_CHUNK_BYTES // 8, 4)).astype(np.float16)
    sums = table_checksums(table)
    assert len(sums) == -(-table.nbytes // CHECKSUM_CHUNK_BYTES)
    edited = table.copy()
    edited.reshape(-1)[-1] += 1
    assert table_checksums(edited)[:-1] == sums[:-1] and table_checksums(edited)[-1] != sums[-1]
