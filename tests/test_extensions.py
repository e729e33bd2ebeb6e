"""Extension points used from outside the packages: ``tests.ext_plugins`` registers a curriculum, an agent kind,
an env id and a metric (no edit to the packages); here they go through ``benchmark run``, ``benchmark eval`` and
``benchmark submit``.

The run's own evaluation and the leaderboard's (its sandboxed child) are the same loop: on the same checkpoint
and episodes they give identical per-episode results. Real rendering everywhere (32x32, the smoke preset).
"""

from __future__ import annotations

import json
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest
import torch
from mani_skill.utils.registration import REGISTERED_ENVS

import tests.ext_plugins  # noqa: F401  (registers the extensions)
from astarnav_core import registry as plugins
from astarnav_core.registry import GROUPS
from benchmark.cli import main as cli_main
from benchmark.run import check_cached_env, check_task
from curricula import (
    CurriculumError,
    WaypointCurriculum,
    curriculum_names,
    curriculum_spec,
    make_curriculum,
    register_curriculum,
    uses_scale,
)
from leaderboard import BenchmarkDef, LeaderboardError, Manifest, Store, build_site, leaderboard, register_benchmark_def
from leaderboard.registry import get_kind, register_kind
from leaderboard.store import METRICS
from scene_import import build_procedural
from tasks import TaskError, make_env, make_episodes
from tasks.metric_plugins import plugin_metric_names
from tasks.vector import pointnav_env_ids

SIZE = 32


BENCH = BenchmarkDef("ext-test-v1", "quantico-0", "quantico", 0, n_episodes=2, split="test", env_id="ExtNav-v1")


# ------------------------------------------------------------------------------------------ fast checks
@pytest.fixture(scope="module")
def home(tmp_path_factory):
    root = tmp_path_factory.mktemp("home")
    return root, build_procedural("quantico", 0, data_root=root)


def test_registered_extensions_are_listed_and_built(home):
    tmp_path, bundle = home
    assert "midpoint-test" in curriculum_names()
    cur = make_curriculum("midpoint-test", bundle.navmap)
    ep = make_episodes(bundle, "val", 1, seed=0)[0]
    assert len(cur.goal_sequence(ep.start_xy, ep.goal_xy)) == 2
    check_task("pointnav", "midpoint-test", "ExtNav-v1")  # benchmark run takes every registered curriculum
    check_task("pointnav", "wp1")  # make_curriculum takes it (WP-1 is PointNav), so run does too
    assert get_kind("turn-then-walk-test").visual is False
    assert "ExtNav-v1" in pointnav_env_ids() and "PointNav-v1" in pointnav_env_ids()
    with pytest.raises(TaskError, match="unknown env id 'Nope-v1'"):
        make_env(scene=bundle.name, data_root=tmp_path, env_id="Nope-v1")
    other = next(uid for uid in REGISTERED_ENVS if uid not in pointnav_env_ids())  # ManiSkill's own tasks
    with pytest.raises(TaskError, match="not a PointNav task"):
        make_env(scene=bundle.name, data_root=tmp_path, env_id=other)


def test_only_unknown_options_are_user_errors(home):
    bundle = home[1]

    @register_curriculum("buggy-test", listed=False, replace=True)
    def buggy(navmap, scale=1.0):
        return len(None)  # a bug inside the builder: a TypeError that must not become a user error

    with pytest.raises(CurriculumError, match="unexpected keyword argument 'window'"):
        make_curriculum("buggy-test", bundle.navmap, window=3)
    with pytest.raises(TypeError, match="NoneType"):
        make_curriculum("buggy-test", bundle.navmap)


def test_only_the_episode_schedules_depend_on_the_curriculum_scale():
    """``uses_scale`` decides whether two runs differing only in ``--curriculum-scale`` train the same (a study's
    twins); a plugin's function builder, which cannot say, is taken to depend on it."""
    assert [uses_scale(n) for n in ("pointnav", "wp4", "adaptive")] == [False, False, False]
    assert uses_scale("swp10") and uses_scale("fwp")

    @register_curriculum("scaled-test", listed=False, replace=True)
    def scaled(navmap, scale=1.0):
        return WaypointCurriculum(navmap, n=2, scale=scale)

    assert uses_scale("scaled-test")


def test_entry_points_register_on_first_use_and_a_broken_plugin_is_named(tmp_path, monkeypatch):
    """A separate package's entry point: its module is imported the first time the registry is asked."""
    (tmp_path / "probe_plugin.py").write_text(
        "from curricula import WaypointCurriculum, register_curriculum\n"
        "register_curriculum('probe-ep', listed=False, n=3)(WaypointCurriculum)\n"
    )
    (tmp_path / "broken_plugin.py").write_text("raise RuntimeError('no')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    found = {GROUPS["curricula"]: "probe_plugin", GROUPS["metrics"]: "broken_plugin"}
    monkeypatch.setattr(plugins, "_loaded", set())
    monkeypatch.setattr(
        plugins, "entry_points", lambda group: [EntryPoint("probe", found[group], group)] if group in found else []
    )
    assert curriculum_spec("probe-ep").fixed == {"n": 3}
    with pytest.raises(plugins.PluginError, match="plugin 'probe' .broken_plugin. of astar_nav_bench.metrics"):
        plugin_metric_names()


def test_a_plugin_env_that_changes_lighting_is_refused_for_cached_training(home, tmp_path, capsys):
    """ExtNav-v1 adds a light: its views differ from PointNav-v1's, so a latent cache rendered as PointNav-v1
    renders is not what it shows; ``benchmark run`` refuses it for cached training, before writing anything."""
    root, bundle = home
    ep = make_episodes(bundle, "val", 1, seed=0)
    views = {}
    for env_id in ("PointNav-v1", "ExtNav-v1"):
        env = make_env(scene=bundle.name, episodes=ep, data_root=root, sensor_width=16, sensor_height=16, env_id=env_id)
        views[env_id] = env.reset(seed=0)[0]
        env.close()
    assert torch.equal(views["PointNav-v1"]["depth"], views["ExtNav-v1"]["depth"])  # the same pose
    assert (views["ExtNav-v1"]["rgb"].float() - views["PointNav-v1"]["rgb"].float()).abs().mean() > 10

    data = tmp_path / "data"
    argv = ["run", "--preset", "smoke", "--env-id", "ExtNav-v1", "--data-root", str(data)]
    assert cli_main(argv) == 2  # the smoke preset trains on cached latents
    err = capsys.readouterr().err
    assert "--env-id ExtNav-v1: cached training reads latents rendered as PointNav-v1 renders" in err
    assert "--obs rendered" in err and not (data / "runs").exists()
    check_cached_env("rendered", "ExtNav-v1")  # rendered training renders through the env: accepted
    check_cached_env("cached", "PointNav-v1")  # declares cache_compatible itself


def test_a_built_in_agent_kind_cannot_be_replaced():
    with pytest.raises(LeaderboardError, match="agent kind 'policy' is already registered"):
        register_kind("policy", "tests.ext_plugins:turn_then_walk")
    assert get_kind("policy").factory != "tests.ext_plugins:turn_then_walk"
    same = get_kind("turn-then-walk-test")  # the same kind again (a module imported twice) is no conflict
    register_kind(same.name, same.factory, same.needs_weights, same.visual, same.seeded, same.check, same.batched)
    with pytest.raises(LeaderboardError, match="'turn-then-walk-test' is already registered"):
        register_kind(same.name, same.factory, visual=True)


# ------------------------------------------------------------------------------------------ end to end
@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """``benchmark run --preset smoke`` with the test curriculum on the test env id (evaluated in process), rendered."""
    root = tmp_path_factory.mktemp("ext")
    argv = [
        "run",
        "--preset",
        "smoke",
        "--curriculum",
        "midpoint-test",
        "--env-id",
        "ExtNav-v1",
        "--obs",
        "rendered",  # its lights are not the latent cache's: cached training refuses it
        "--name",
        "ext",
        "--data-root",
        str(root),
    ]
    assert cli_main(argv) == 0
    register_benchmark_def(BENCH)  # its held-out file is the run's test file: <scene>/episodes/test.json.gz
    return root / "runs" / "ext"


def common(run_dir: Path) -> list[str]:
    return ["--benchmark", BENCH.name, "--data-root", str(run_dir.parent.parent)]


@pytest.mark.slow
def test_run_eval_and_submit_agree_episode_for_episode(run_dir, tmp_path):
    metrics = json.loads((run_dir / "metrics.json").read_text())
    cfg = json.loads((run_dir / "config.json").read_text())
    assert cfg["env_id"] == "ExtNav-v1" and cfg["curriculum"] == "midpoint-test"
    assert metrics["leaderboard"] is None and metrics["train"]["curriculum"]["curriculum"] == "midpoint-test"
    own = metrics["test_episodes"]
    assert len(own) == 2 and [e["episode_index"] for e in own] == [0.0, 1.0]

    out = tmp_path / "eval.json"
    assert cli_main(["eval", str(run_dir), *common(run_dir), "--json", str(out)]) == 0
    assert json.loads(out.read_text())["episodes"] == own

    assert cli_main(["submit", str(run_dir), "--name", "ext-policy", "--videos", "0", *common(run_dir)]) == 0
    with Store.open(run_dir.parent.parent) as store:
        sid = next(s["id"] for s in store.submissions(BENCH.name) if s["name"] == "ext-policy")
        rows = store.episodes(sid)
    stored = [*METRICS, "excess_path_test", "turns_test"]  # the plugin metrics are recorded too
    assert [{m: r[m] for m in stored} for r in rows] == [{m: e[m] for m in stored} for e in own]
    assert own[0]["excess_path_test"] == pytest.approx(own[0]["path_length"] - own[0]["geodesic_distance"])
    with Store.open(run_dir.parent.parent) as store:  # shown unranked beside the ranked metrics, on the site too
        entry = next(e for e in leaderboard(store, BENCH.name) if e.name == "ext-policy")
        site = build_site(store, tmp_path / "site", BENCH.name, run_dir.parent.parent)
    assert list(entry.plugin_estimates) == ["excess_path_test", "turns_test"]
    assert entry.plugin_estimates["excess_path_test"].mean == pytest.approx(
        sum(e["excess_path_test"] for e in own) / len(own)
    )
    page = (site.parent / "entries").glob("*.html")
    turns = entry.plugin_estimates["turns_test"]
    assert turns.mean == pytest.approx(sum(e["turns_test"] for e in own) / len(own))
    row = f'<tr><th class="l">turns</th><td>{turns.mean:.1f}</td><td>[{turns.low:.1f}, {turns.high:.1f}]</td>'
    assert any("Plugin metrics" in f.read_text() and "excess_path_test" in f.read_text() for f in page)
    assert any(row in f.read_text() for f in (site.parent / "entries").glob("*.html"))  # its declared label, format


@pytest.mark.slow
def test_a_registered_agent_kind_is_evaluated_and_ranked(run_dir, tmp_path, capsys):
    folder = tmp_path / "walker"
    folder.mkdir()
    Manifest(agent_kind="turn-then-walk-test", sensor_width=SIZE, sensor_height=SIZE).save(folder / "manifest.json")
    out = tmp_path / "walker.json"
    assert cli_main(["eval", str(folder), *common(run_dir), "--json", str(out)]) == 0
    played = json.loads(out.read_text())["episodes"]
    assert len(played) == 2 and all(e["path_length"] > 0 for e in played)
    assert cli_main(["submit", str(folder), "--name", "walker", "--videos", "0", *common(run_dir)]) == 0
    assert "walker: ranked on ext-test-v1" in capsys.readouterr().out
