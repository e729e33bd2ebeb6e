"""A benchmark of held-out homes (``BenchmarkDef.held_out_homes``, the shape of ``pointnav-unseen-v1``) on the cheap
procedural family: two homes of three episodes each, rendered at 32 px in the leaderboard's sandboxed child.

Evaluation plays the homes in order with home-named episode ids, the pin covers every home's file, a run naming a
held-out home is refused, and the board and site show the homes an entry trained on.
"""

from __future__ import annotations

import gzip
import json
from dataclasses import replace

import pytest

from benchmark.cli import main as cli_main
from benchmark.presets import get_preset
from benchmark.run_config import RunConfig
from leaderboard import BenchmarkDef, Store, build_site, leaderboard, prepare_benchmark, submit
from leaderboard.benchmarks import _BENCHMARKS, episode_set_sha256, get_benchmark, register_benchmark_def
from leaderboard.errors import LeaderboardError, SubmissionRefused
from leaderboard.evaluate import EvalLimits
from leaderboard.held_out import HeldOutHome, check_trainable, free_seeds
from leaderboard.protection import check_not_benchmark_file, check_scene_replaceable
from leaderboard.ranking import Entry
from leaderboard.registry import agent_kinds, register_kind
from leaderboard.submission import Manifest
from scene_import.bundle import sha256_file
from tasks.episodes import load_episodes
from tests.test_leaderboard_eval import FieldAgent, baseline

HOMES = ("quantico-90", "quantico-91")
BENCH = BenchmarkDef("unseen-test-v1", HOMES[0], "quantico", 90, n_episodes=3, episode_seed=5, held_out_homes=HOMES)
LIMITS = EvalLimits(episode_s=120, total_s=900, startup_s=300, progress=False)


class SeeingFieldAgent(FieldAgent):
    """The field-descending agent, played rendered: every observation must be a real 32 px frame."""

    def act(self, obs):
        assert obs["rgb"].shape == (1, 32, 32, 3) and obs["rgb"].float().std() > 0
        return super().act(obs)


def seeing_agent(env, manifest, ctx):
    return SeeingFieldAgent(env.navmap)


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    register_benchmark_def(BENCH)
    if "unseen-seeing" not in agent_kinds():
        register_kind("unseen-seeing", f"{__name__}:seeing_agent")
    yield tmp_path_factory.mktemp("unseen")
    _BENCHMARKS.pop(BENCH.name)


def trained_on(folder, homes: list[str]):
    """``folder``'s manifest, now saying it trained in ``homes``."""
    manifest = json.loads((folder / "manifest.json").read_text()) | {"trained_on": homes}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


def test_evaluation_plays_every_home_in_order_with_home_named_ids(root):
    out = submit(baseline(root, "unseen-seeing"), "seeing", BENCH.name, root, limits=LIMITS)
    store = Store.open(root)
    rows = store.episodes(out.submission_id) if out.status == "ranked" else []
    assert [r["episode_id"] for r in rows] == [f"{home}/{i}" for home in HOMES for i in range(3)], out.message
    files = BENCH.episode_files(root)
    expected = [ep.geodesic_distance for _, path in files for ep in load_episodes(path)]
    assert [r["geodesic_distance"] for r in rows] == pytest.approx(expected, abs=1e-4)
    assert min(r["success"] for r in rows) == 1.0
    record = store.benchmark(BENCH.name)
    assert record["n_episodes"] == 6 and record["scene"] == ",".join(HOMES)
    assert json.loads(record["protocol"])["homes"] == list(HOMES)
    trajs = store.trajectories(out.submission_id)  # the first home's, drawn on its navmap
    assert [t["episode"] for t in trajs] == [0, 1, 2]
    partial = submit(
        baseline(root, "unseen-seeing", seed=1), "seeing-4", BENCH.name, root, limits=replace(LIMITS, max_episodes=4)
    )
    ids = [r["episode_id"] for r in store.episodes(partial.submission_id)]
    assert ids == ["quantico-90/0", "quantico-90/1", "quantico-90/2", "quantico-91/0"]


def test_eval_plays_the_homes_and_records_nothing(root, tmp_path):
    out, before = tmp_path / "eval.json", len(Store.open(root).submissions())
    argv = ["eval", str(baseline(root, "unseen-seeing", seed=4)), "--benchmark", BENCH.name, "--episodes", "4"]
    assert cli_main([*argv, "--json", str(out), "--data-root", str(root)]) == 0
    ids = [e["episode_id"] for e in json.loads(out.read_text())["episodes"]]
    assert ids == ["quantico-90/0", "quantico-90/1", "quantico-90/2", "quantico-91/0"]
    assert len(Store.open(root).submissions()) == before


def test_pin_covers_every_home_and_a_changed_home_is_refused(root):
    files = BENCH.episode_files(root)
    store = Store.open(root)
    prepare_benchmark(BENCH.name, store, root)  # builds, writes and pins on first use (else checks)
    pinned = store.benchmark(BENCH.name)["episodes_sha256"]
    assert pinned == episode_set_sha256([(home, sha256_file(path)) for home, path in files])
    second = files[1][1]
    original = second.read_bytes()
    doc = json.loads(gzip.decompress(original))
    doc["episodes"][0]["info"]["geodesic_distance"] += 1.0
    second.write_bytes(gzip.compress(json.dumps(doc).encode()))
    try:
        with pytest.raises(LeaderboardError, match=f"{second}: episode file .* was changed"):
            submit(baseline(root, "unseen-seeing", seed=2), "other", BENCH.name, root, limits=LIMITS)
    finally:
        second.write_bytes(original)
    for _, path in files:
        with pytest.raises(LeaderboardError, match="never replaced"):
            check_not_benchmark_file(path, root)
    with pytest.raises(LeaderboardError, match=f"scene '{HOMES[1]}' holds the held-out episodes"):
        check_scene_replaceable(HOMES[1], root)


def test_run_naming_a_held_out_home_is_refused(root, capsys):
    assert free_seeds("quantico") == "0-89, 92 and up"
    with pytest.raises(HeldOutHome, match="home quantico-91 is held out by benchmark unseen-test-v1"):
        check_trainable(("quantico-0", "quantico-91"))
    preset = get_preset("smoke")
    with pytest.raises(HeldOutHome, match="free: 0-89, 92 and up"):
        RunConfig("r", "pointnav", "swp10", "quantico-90", 0, "PointNav-v1", 10, preset, "cached")
    for how in (["--scenes", "quantico:89-90"], ["--scene", "quantico-91"]):
        code = cli_main(["run", *how, "--preset", "smoke", "--name", "refused", "--data-root", str(root)])
        err = capsys.readouterr().err
        assert code == 2 and "is held out by benchmark unseen-test-v1" in err and len(err.strip().splitlines()) == 1
    assert not (root / "runs" / "refused").exists()


def test_board_and_site_show_the_homes_an_entry_trained_on(root, capsys, tmp_path):
    homes = ["quantico-0", "quantico-1", "quantico-2"]
    out = submit(trained_on(baseline(root, "unseen-seeing", seed=3), homes), "multi", BENCH.name, root, limits=LIMITS)
    assert out.status == "ranked", out.message
    argv = ["leaderboard", "baselines", "--benchmark", BENCH.name, "--sensor", "32", "--data-root", str(root)]
    assert cli_main(argv) == 0  # benchmark.record.record_baselines: random and A* oracle
    assert capsys.readouterr().out.count("ranked on unseen-test-v1") == 2
    entries = {e.name: e for e in leaderboard(Store.open(root), BENCH.name)}
    assert entries["multi"].trained_on == "quantico-0-2" and entries["random"].trained_on == "-"
    assert entries["oracle-astar"].estimates["spl"].mean > 0.8
    assert cli_main(["leaderboard", "--benchmark", BENCH.name, "--data-root", str(root)]) == 0
    table = capsys.readouterr().out
    assert "trained on" in table and "quantico-0-2" in table
    index = build_site(Store.open(root), tmp_path / "site", BENCH.name, root)
    page = index.read_text()
    assert "trained on" in page and "quantico-0-2" in page and "2 held-out homes quantico-90-91" in page
    entry = (index.parent / "entries" / f"entry-{entries['multi'].submission_id}.html").read_text()
    assert "quantico-0, quantico-1, quantico-2" in entry


def test_old_entries_show_their_scene_or_nothing():
    def entry(manifest):
        return Entry(1, 1, "old", "b", "0" * 64, manifest)

    assert entry({"agent_kind": "policy", "extra": {"scene": "quantico-0"}}).trained_on == "quantico-0"
    scenes = {"scene": "gibson-quantico-0", "scenes": ["gibson-quantico-0", "gibson-quantico-1"]}
    assert entry({"agent_kind": "policy", "extra": scenes}).trained_on == "gibson-quantico-0-1"
    assert entry({"agent_kind": "random"}).trained_on == "-"
    with pytest.raises(SubmissionRefused, match="invalid scene name in the manifest's 'trained_on'"):
        Manifest.from_dict({"agent_kind": "random", "trained_on": ["[bold]x"]}, "manifest.json")


def test_built_in_unseen_benchmark_is_five_reserved_gibson_homes():
    bench = get_benchmark("pointnav-unseen-v1")
    assert bench.homes == tuple(f"gibson-quantico-{s}" for s in range(100, 105)) and bench.n_episodes == 100
    assert free_seeds("gibson-quantico") == "0-99, 105 and up"
    v2 = get_benchmark("pointnav-quantico-v2")  # one-home benchmarks keep their one scene and protocol
    assert v2.homes == ("gibson-quantico-0",) and "homes" not in v2.protocol()
    assert episode_set_sha256([("gibson-quantico-0", "ab" * 32)]) == "ab" * 32  # its pin: the file's own sha256
