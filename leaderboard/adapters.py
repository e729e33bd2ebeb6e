"""Factories of the built-in agent kinds, registered by decorator: ``factory(env, manifest, ctx) -> agent``.

``ctx`` holds ``checkpoint`` (path or None, already checked to be weights-only), ``weights`` (its
tensors), ``folder`` (the submission folder), ``device`` and ``data_root``. Bad submissions raise
``AstarNavError`` subclasses: the evaluation reports them as a refused submission, not a crash.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .errors import SubmissionRefused
from .registry import register_agent_kind


@register_agent_kind("random", visual=False, batched=True)
def random_agent(env: Any, manifest: dict[str, Any], ctx: dict[str, Any]) -> Any:
    """Uniform random actions, seeded by the manifest's seed."""
    from agents.baselines import RandomAgent

    return RandomAgent(num_actions=env.num_actions, seed=int(manifest.get("seed", 0)))


@register_agent_kind("oracle", visual=False, seeded=False, batched=True)
def oracle_agent(env: Any, manifest: dict[str, Any], ctx: dict[str, Any]) -> Any:
    """Follows the A* path on the env's navmap (the upper bound)."""
    from agents.baselines import OracleAgent

    return OracleAgent(env.navmap)


def _vae_file(env: Any, manifest: dict[str, Any], ctx: dict[str, Any]) -> Path:
    ref = manifest.get("vae")
    if ref:
        p = Path(ref).expanduser()
        p = p if p.is_absolute() else Path(ctx["folder"]) / p
    else:
        from agents.perception import vae_path

        p = vae_path(env.bundle, manifest.get("preset", "cpu"))
    if not p.is_file():
        raise SubmissionRefused(f"VAE checkpoint {p} (manifest 'vae' = {ref!r}) not found")
    if p.suffix != ".safetensors":
        raise SubmissionRefused(f"VAE checkpoint {p}: only .safetensors VAE files are accepted")
    return p


def check_policy_checkpoint(weights: dict[str, Any], path: Path) -> None:
    """Refuse a policy checkpoint whose config is not the package's schema (``agents.policy.schema``)."""
    from agents.policy.errors import CheckpointMismatch
    from agents.policy.schema import checked_infos

    try:
        checked_infos(weights.get("infos"), str(path))
    except CheckpointMismatch as exc:
        raise SubmissionRefused(str(exc)) from exc


@register_agent_kind("policy", needs_weights=True, check=check_policy_checkpoint, batched=True)
def policy_agent(env: Any, manifest: dict[str, Any], ctx: dict[str, Any]) -> Any:
    """The greedy PPO-LSTM policy of a training run over its frozen twin-VAE encoder."""
    from agents.perception import TwinEncoder
    from agents.policy.agent import PolicyAgent

    if ctx["checkpoint"] is None:
        raise SubmissionRefused("agent kind 'policy' needs a checkpoint")
    vae = _vae_file(env, manifest, ctx)
    use_mu = (manifest.get("extra") or {}).get("use_mu")  # as in training: the posterior mean, or sampled z
    encoder = TwinEncoder.load(vae, device=ctx["device"], seed=int(manifest.get("seed", 0)), use_mu=use_mu)
    width = int(encoder.config.width)
    size = (int(manifest["sensor_width"]), int(manifest["sensor_height"]))
    if size != (width, width):
        raise SubmissionRefused(
            f"{vae}: the VAE encodes {width}x{width} observations but the manifest asks for "
            f"{size[0]}x{size[1]}; a checkpoint for another observation size"
        )
    return PolicyAgent.from_checkpoint(ctx["checkpoint"], encoder)
