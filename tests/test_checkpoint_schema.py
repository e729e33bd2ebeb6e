"""A policy checkpoint never chooses code: its config is checked against the package's schema before any model.

The exploit from issue 15: a weights-only checkpoint whose ``distribution_cfg`` names ``pydoc:pipepager`` with a
shell command; rsl-rl would import and call it while building the actor.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from agents.evaluate import checked_action
from agents.policy import CheckpointMismatch, PolicyAgent, actor_from_checkpoint
from agents.policy.config import DEFAULT_INPUTS, PAPER_NETWORK, model_cfg
from agents.policy.schema import ACTOR_SCHEMA, DISTRIBUTION_SCHEMA
from benchmark.cli import main as cli_main
from leaderboard import BenchmarkDef, Manifest, Store, SubmissionRefused, load_submission, register_benchmark_def
from tests.policy_fixtures import policy_checkpoint

BENCH = BenchmarkDef("schema-test-v1", "quantico-0", "quantico", 0, n_episodes=2, episode_seed=7)


def exploit(marker: Path):
    def edit(infos: dict) -> None:
        infos["actor_cfg"]["distribution_cfg"] = {"class_name": "pydoc:pipepager", "cmd": f"touch {marker}"}

    return edit


def policy_submission(folder: Path, **kw) -> Path:
    """A run-like folder as `benchmark run` writes it: a real (random-init) 64 px VAE, model.pt, manifest.json."""
    from agents.perception import TwinVAE, make_config, save_checkpoint

    folder.mkdir(parents=True)
    save_checkpoint(folder / "vae.safetensors", TwinVAE(make_config("cpu")))
    policy_checkpoint(folder / "model.pt", obs_dim=2 * 128 + 4, **kw)
    Manifest(agent_kind="policy", vae="vae.safetensors", checkpoint="model.pt").save(folder / "manifest.json")
    return folder


def test_foreign_class_name_in_checkpoint_never_runs(tmp_path):
    marker = tmp_path / "FILE"
    ckpt = policy_checkpoint(tmp_path / "evil.pt", edit=exploit(marker))
    with pytest.raises(CheckpointMismatch, match=r"infos\.actor_cfg\.distribution_cfg\.class_name = 'pydoc:pipepager'"):
        actor_from_checkpoint(ckpt)
    ckpt.with_suffix(".json").write_text(json.dumps({"agent_kind": "policy"}))
    with pytest.raises(SubmissionRefused, match="distribution_cfg.class_name"):
        load_submission(ckpt)
    foreign_model = policy_checkpoint(
        tmp_path / "model.pt", edit=lambda i: i["actor_cfg"].update(class_name="os:system")
    )
    with pytest.raises(CheckpointMismatch, match=r"infos\.actor_cfg\.class_name = 'os:system'"):
        actor_from_checkpoint(foreign_model)
    assert not marker.exists()


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda i: i["actor_cfg"].update(extra_layer=3), "infos.actor_cfg.extra_layer"),
        (
            lambda i: i["actor_cfg"]["distribution_cfg"].update(init_logit_scale=1.0),
            "distribution_cfg.init_logit_scale",
        ),
        (lambda i: i["actor_cfg"].update(activation="torch.nn:Module"), "infos.actor_cfg.activation"),
        (lambda i: i["actor_cfg"].update(trunk_dims="512"), "infos.actor_cfg.trunk_dims"),
        (lambda i: i["signature"].update(obs_dim=-1), "infos.signature.obs_dim"),
        (lambda i: i["env_cfg"].update(goal_encoding="pickle"), "infos.env_cfg.goal_encoding"),
        (lambda i: i["actor_cfg"].pop("rnn_type"), "infos.actor_cfg.rnn_type is missing"),
    ],
)
def test_unknown_or_invalid_config_key_is_refused_naming_it(tmp_path, edit, key):
    ckpt = policy_checkpoint(tmp_path / "odd.pt", edit=edit)
    with pytest.raises(CheckpointMismatch, match=key.replace(".", r"\.")):
        actor_from_checkpoint(ckpt)


def test_schema_covers_the_config_the_trainer_writes(tmp_path):
    cfg = model_cfg(PAPER_NETWORK, 3, inputs=DEFAULT_INPUTS)
    assert set(cfg) <= set(ACTOR_SCHEMA) and set(cfg["distribution_cfg"]) == set(DISTRIBUTION_SCHEMA)
    actor, infos = actor_from_checkpoint(policy_checkpoint(tmp_path / "ok.pt"))
    assert type(actor.distribution).__name__ == "CategoricalDistribution" and infos["env_cfg"]["goal_encoding"]


def test_nan_weights_make_the_agent_emit_nan(tmp_path):
    actor, _ = actor_from_checkpoint(policy_checkpoint(tmp_path / "nan.pt", obs_dim=260, nan_weights=True))

    class Encoder:  # the obs -> latent step is not under test here: zero latents of the right size
        nz = 128

        def encode(self, rgb, depth):
            return torch.zeros(1, 128), torch.zeros(1, 128)

    agent = PolicyAgent(actor, Encoder(), "cos_sin")
    obs = {
        "rgb": torch.zeros(1, 8, 8, 3, dtype=torch.uint8),
        "depth": torch.zeros(1, 8, 8, 1),
        "pointgoal": torch.tensor([[2.0, 0.5]]),
        "heading": torch.zeros(1, 1),
    }
    action = agent.act(obs)
    assert torch.isnan(action).all()
    with pytest.raises(Exception, match="NaN action"):
        checked_action(action, 1, 3)


def test_cli_eval_and_submit_refuse_foreign_class_before_building(tmp_path, capsys):
    register_benchmark_def(BENCH)
    marker = tmp_path / "FILE"
    sub = policy_submission(tmp_path / "sub", edit=exploit(marker))
    root = tmp_path / "data"
    common = ["--benchmark", BENCH.name, "--data-root", str(root)]
    assert cli_main(["eval", str(sub), *common]) == 2
    assert "distribution_cfg.class_name" in capsys.readouterr().err
    assert cli_main(["submit", str(sub), "--name", "evil", *common]) == 2
    assert "refused before building any model" in capsys.readouterr().err
    assert not marker.exists()
    assert not (root / "scenes").exists()  # refused before the benchmark, its scene or any model was built
    if (root / "leaderboard.sqlite").exists():
        store = Store.open(root)
        assert store.submissions() == [] and store.failures() == []
