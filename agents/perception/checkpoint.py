"""Weights-only checkpoints: one safetensors file, the VAE config as JSON in its metadata."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save as st_save

from astarnav_core.atomic import atomic_file
from scene_import.bundle import SceneBundle

from .config import VAE_PRESETS, VAEConfig
from .errors import CheckpointError
from .model import TwinVAE

CHECKPOINT_FORMAT = "astarnav-twin-vae/1"


def vae_path(bundle: SceneBundle, preset: str = "cpu", nz: int | None = None) -> Path:
    """Where ``benchmark vae train`` writes a scene's checkpoint (a non-default Nz adds a suffix)."""
    default_nz = VAE_PRESETS.get(preset, VAE_PRESETS["cpu"])["nz"]
    suffix = f"-nz{nz}" if nz is not None and nz != default_nz else ""
    return bundle.path / "vae" / f"{preset}{suffix}.safetensors"


def save_checkpoint(path: Path, model: TwinVAE, info: dict[str, Any] | None = None) -> None:
    """Write the model's state dict and config atomically (a crash leaves the previous file whole)."""
    tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    meta = {"format": CHECKPOINT_FORMAT, "config": json.dumps(model.cfg.to_dict()), "info": json.dumps(info or {})}
    data = st_save(tensors, metadata=meta)
    with atomic_file(Path(path)) as fh:
        fh.write(data)


def _read(path: str | Path, tensors: bool) -> tuple[dict[str, torch.Tensor], VAEConfig, dict[str, Any]]:
    path = Path(path).expanduser()
    if not path.is_file():
        raise CheckpointError(f"VAE checkpoint not found: {path}")
    try:
        with safe_open(str(path), framework="pt") as fh:
            meta = fh.metadata() or {}
            weights = {k: fh.get_tensor(k) for k in fh.keys()} if tensors else {}
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{path}: not a safetensors VAE checkpoint ({exc})") from exc
    if meta.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not a twin-VAE checkpoint (format {meta.get('format')!r})")
    try:
        cfg = VAEConfig.from_dict(json.loads(meta["config"]), source=str(path))
        info = json.loads(meta.get("info", "{}"))
    except (KeyError, json.JSONDecodeError, TypeError) as exc:
        raise CheckpointError(f"{path}: corrupt VAE config ({exc})") from exc
    return weights, cfg, info


def read_vae_checkpoint(path: str | Path) -> tuple[dict[str, torch.Tensor], VAEConfig, dict[str, Any]]:
    """(state dict, config, info) of a checkpoint; CheckpointError naming the file if unusable."""
    return _read(path, tensors=True)


def read_vae_config(path: str | Path) -> VAEConfig:
    """The config of a checkpoint (its header only, no tensors read); CheckpointError naming the file."""
    return _read(path, tensors=False)[1]


def read_vae_info(path: str | Path) -> dict[str, Any]:
    """The info a checkpoint was saved with (its header only): scene or homes, views, iteration, held-out errors."""
    return _read(path, tensors=False)[2]


def unfinished_reason(cfg: VAEConfig, info: dict[str, Any]) -> str:
    """'' for a checkpoint of a finished training (or one that does not say); else how far its training got."""
    it = info.get("iteration")
    if isinstance(it, int) and it < cfg.iterations:
        return f"its training stopped at iteration {it} of {cfg.iterations}"
    return ""


def unfinished(path: str | Path) -> str:
    """Why the checkpoint at ``path`` is not a finished model ('' when it is): a VAE written before unfinished
    training was kept apart (``resume.py``) may hold an interrupted run's weights."""
    return unfinished_reason(*_read(path, tensors=False)[1:])


def load_model(path: str | Path, expect: VAEConfig | None = None) -> tuple[TwinVAE, dict[str, Any]]:
    """A ``TwinVAE`` from a checkpoint; with ``expect``, refuse one of another preset or architecture. A
    checkpoint of an interrupted training is refused, naming the way out."""
    tensors, cfg, info = read_vae_checkpoint(path)
    why = unfinished_reason(cfg, info)
    if why:
        raise CheckpointError(
            f"VAE {path}: {why}, so it is not a trained model (written before unfinished training was kept "
            "apart); delete it, and a run or `benchmark vae train` trains it again"
        )
    if expect is not None and not cfg.same_architecture(expect):
        raise CheckpointError(
            f"{path}: checkpoint of preset {cfg.preset!r} ({cfg.width}px, channels {list(cfg.channels)}, "
            f"Nz {cfg.nz}) does not match preset {expect.preset!r} ({expect.width}px, channels "
            f"{list(expect.channels)}, Nz {expect.nz})"
        )
    model = TwinVAE(cfg)
    try:
        model.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit its config ({str(exc).splitlines()[0]})") from exc
    return model, info
