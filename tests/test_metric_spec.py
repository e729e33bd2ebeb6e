"""Metrics declared once: the declaration drives the env's episode info, the store's columns, the ranking's
columns and the study table; plugin metrics are declared the same way, and a stateful one (``TurnCount`` of
``tests.ext_plugins``: reset at episode start, updated every step) goes from a rendered rollout to the site."""

from __future__ import annotations

import pytest
import torch

import tests.ext_plugins  # noqa: F401  (registers excess_path_test and the stateful turns_test)
from agents.evaluate import play_episodes
from astarnav_core import metric_spec
from astarnav_core.metric_spec import MetricSpec, spec_of
from benchmark.study.report import CSV_FIELDS, TABLE_HEAD
from leaderboard import Store, build_site, leaderboard
from leaderboard.ranking import COLUMNS, ranking_rule
from leaderboard.schema import TABLES
from scene_import import build_procedural
from tasks import TaskError, make_env, make_episodes
from tasks.goals import FinalGoalProvider
from tasks.lifecycle import METRIC_KEYS
from tasks.metric_plugins import register_metric, unregister_metric
from tasks.motion import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT
from tasks.nav_core import NavCore

SIZE = 32


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    root = tmp_path_factory.mktemp("home")
    return root, build_procedural("quantico", 0, data_root=root)


def test_the_declaration_drives_store_ranking_and_study():
    names = metric_spec.builtin_names()
    assert names == tuple(m.name for m in metric_spec.BUILTIN_METRICS)
    assert all(f"{m} REAL NOT NULL" in TABLES["episodes"] for m in names)  # a column each
    assert set(names) - {"steps"} <= set(METRIC_KEYS)  # info["episode"] carries each
    assert [m.name for m in metric_spec.ranked_specs()] == ["spl", "success"] and ranking_rule() == "SPL, then success"
    labels = [m.label for m in metric_spec.shown_specs()]
    assert labels == ["SPL", "success", "SoftSPL"]
    assert COLUMNS[3:6] == tuple(labels) and TABLE_HEAD[3:6] == tuple(labels)
    assert CSV_FIELDS[7:10] == tuple(m.name for m in metric_spec.shown_specs())  # after curriculum .. test_waypoints
    assert spec_of("never_registered") == MetricSpec("never_registered")  # a store's metric, plugin not loaded


def test_plugin_metrics_are_declared_like_the_built_ins():
    assert spec_of("turns_test").label == "turns" and spec_of("turns_test").better == "lower"
    assert spec_of("excess_path_test").label == "excess_path_test" and not spec_of("excess_path_test").builtin
    with pytest.raises(TaskError, match="'spl' is built in"):
        register_metric("spl")(lambda ev: ev["spl"])
    with pytest.raises(TaskError, match="better 'up'"):
        register_metric("bad_better_test", better="up")
    with pytest.raises(TaskError, match="lacks update, value"):
        register_metric("half_measure_test")(type("Half", (), {"reset": lambda self, envs: None}))
    with pytest.raises(TaskError, match="already registered"):
        register_metric("turns_test", label="other")(lambda ev: ev["spl"])
    with pytest.raises(metric_spec.MetricSpecError, match="needs better"):
        MetricSpec("ranked_without_direction", rank=3)


def test_stateful_metric_resets_per_env_in_a_batched_core(home):
    """Three envs of one NavCore (the cached and GPU envs' case): episodes restart in some envs only."""
    bundle = home[1]
    eps = make_episodes(bundle, "val", 3, seed=1)
    core = NavCore(bundle.navmap, 3)
    core.begin([0, 1, 2], eps, [0, 1, 2], FinalGoalProvider())
    turns = torch.zeros(3)
    script = [[TURN_LEFT, MOVE_FORWARD, TURN_RIGHT], [TURN_RIGHT, TURN_RIGHT, MOVE_FORWARD], [MOVE_FORWARD] * 3]
    for step, row in enumerate(script * 2):
        if step == 3:  # env 1 starts a new episode; envs 0 and 2 go on
            core.begin([1], eps[1:2], [1], FinalGoalProvider())
            turns[1] = 0
        action = torch.tensor(row)
        core.step(action)
        turns += ((action == TURN_LEFT) | (action == TURN_RIGHT)).float()
        assert torch.equal(core.evaluation()["turns_test"], turns)
    assert turns.tolist() == [4.0, 1.0, 2.0]  # env 1: one turn since its new episode began


class Scripted:
    """Plays one fixed action list per episode (each ends with STOP)."""

    def __init__(self, scripts: list[list[int]]) -> None:
        self.scripts, self.episode, self.k = scripts, 0, 0

    def act(self, obs: dict) -> torch.Tensor:
        self.k += 1
        return torch.tensor([self.scripts[self.episode][self.k - 1]])

    def reset(self, done_mask: torch.Tensor) -> None:
        if bool(done_mask.any()) and self.k:
            self.episode, self.k = self.episode + 1, 0


def test_stateful_metric_from_a_rendered_rollout_to_the_site(home, tmp_path):
    """PointNav-v1 rendered at 32 px, the evaluation loop: each episode reports the turns it took, counted from
    zero; the store keeps them, the entry page shows their mean under the declared label and format."""
    root, bundle = home
    eps = make_episodes(bundle, "val", 2, seed=0)  # played in file order (split val)
    env = make_env(bundle.name, eps, "val", data_root=root, sensor_width=SIZE, sensor_height=SIZE, stop_action=True)
    scripts = [
        [TURN_LEFT, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, MOVE_FORWARD, STOP],
        [MOVE_FORWARD, TURN_RIGHT, MOVE_FORWARD, STOP],
    ]
    try:
        played = play_episodes(env, Scripted(scripts), 2).episodes
    finally:
        env.close()
    assert [(e["turns_test"], e["steps"]) for e in played] == [(3.0, 6.0), (1.0, 4.0)]
    assert played[0]["excess_path_test"] == pytest.approx(played[0]["path_length"] - played[0]["geodesic_distance"])
    with Store(tmp_path / "lb.sqlite") as store:
        store.register_benchmark("turns-test-v1", bundle.name, "/x/test.json.gz", "e" * 64, 2, {})
        store.add_submission("scripted", "1" * 64, "turns-test-v1", "e" * 64, {"agent_kind": "x"}, played, 1.0)
        entry = leaderboard(store)[0]
        assert entry.plugin_estimates["turns_test"].mean == 2.0
        site = build_site(store, tmp_path / "site", root=root)
    page = (site.parent / "entries" / f"entry-{entry.submission_id}.html").read_text()
    assert '<th class="l">turns</th><td>2.0</td>' in page


def test_a_registered_then_removed_metric_leaves_no_declaration():
    @register_metric("temporary_test", label="temp")
    def temporary(ev):
        return ev["spl"]

    assert spec_of("temporary_test").label == "temp"
    unregister_metric("temporary_test")
    assert spec_of("temporary_test") == MetricSpec("temporary_test")
