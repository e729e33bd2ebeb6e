"""Unfinished VAE training: the state a killed run resumes from, kept apart from the finished checkpoint.

A VAE's checkpoint path holds only a finished model, so "the file exists" means "trained". Every
``checkpoint_every`` iterations the trainer writes ``<stem>.resume.pt`` beside it (weights, optimizer, random
states, losses; one atomic file), and removes it once the finished checkpoint is written. A run started again
with the same config, views and info resumes at that iteration and ends with the weights an uninterrupted run
would have had; a state of other settings is set aside and training starts again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from astarnav_core.atomic import atomic_file

from .config import VAEConfig

RESUME_FORMAT = "astarnav-twin-vae-resume/1"


def resume_path(out: Path) -> Path:
    """Where the unfinished training of the checkpoint ``out`` keeps its state."""
    return Path(out).with_name(f"{Path(out).stem}.resume.pt")


@dataclass
class ResumeState:
    """Where an interrupted training stood: weights, optimizer, random states and the losses so far."""

    iteration: int
    model: dict[str, torch.Tensor]
    optimizer: dict[str, Any]
    generator: torch.Tensor
    rng: torch.Tensor
    losses: list[float]


def _identity(cfg: VAEConfig, info: dict[str, Any], views: int) -> str:
    return json.dumps({"config": cfg.to_dict(), "info": info, "views": views}, sort_keys=True)


def save_resume_state(out: Path, cfg: VAEConfig, info: dict[str, Any], views: int, state: ResumeState) -> None:
    """Write the state of the training of ``out`` at ``state.iteration`` (atomically: a crash keeps the last)."""
    payload = {
        "format": RESUME_FORMAT,
        "identity": _identity(cfg, info, views),
        "iteration": state.iteration,
        "model": state.model,
        "optimizer": state.optimizer,
        "generator": state.generator,
        "rng": state.rng,
        "losses": torch.tensor(state.losses, dtype=torch.float64),
    }
    with atomic_file(resume_path(out)) as fh:
        torch.save(payload, fh)


def load_resume_state(out: Path, cfg: VAEConfig, info: dict[str, Any], views: int) -> tuple[ResumeState | None, str]:
    """The state to resume the training of ``out`` from, or None and why not ('' when there is none)."""
    path = resume_path(out)
    if not path.is_file():
        return None, ""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a torn or foreign file: train from the start
        return None, f"{path.name} is unreadable ({type(exc).__name__}): training from the start"
    if not isinstance(payload, dict) or payload.get("format") != RESUME_FORMAT:
        return None, f"{path.name} is not a VAE training state: training from the start"
    if payload.get("identity") != _identity(cfg, info, views):
        return None, f"{path.name} was saved for other settings or views: training from the start"
    state = ResumeState(
        iteration=int(payload["iteration"]),
        model=payload["model"],
        optimizer=payload["optimizer"],
        generator=payload["generator"],
        rng=payload["rng"],
        losses=[float(x) for x in payload["losses"].tolist()],
    )
    if not 0 < state.iteration < cfg.iterations:
        return None, f"{path.name} is at iteration {state.iteration} of {cfg.iterations}: training from the start"
    return state, f"resuming at iteration {state.iteration} of {cfg.iterations} ({path.name})"


def discard_resume_state(out: Path) -> None:
    """Forget an unfinished training of ``out`` (``--rebuild``, or once the finished checkpoint is written)."""
    resume_path(out).unlink(missing_ok=True)
