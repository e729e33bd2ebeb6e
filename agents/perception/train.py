"""Train a twin VAE on a scene's views: Adam, batch 64, L2 + KL, TensorBoard, atomic checkpoints."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from scene_import.bundle import SceneBundle, sha256_file
from scene_import.sapien_scene import MAX_DEPTH

from .checkpoint import load_model, save_checkpoint, vae_path
from .config import VAEConfig
from .dataset import HELD_OUT_EVERY, ViewSet, concat_views, load_views
from .errors import CheckpointError, DatasetError, TrainingError
from .grid import save_recon_grid
from .model import TwinVAE, vae_loss
from .resume import ResumeState, discard_resume_state, load_resume_state, save_resume_state

LOG_EVERY = 10


@dataclass
class TrainResult:
    """Where the run wrote its files and how it went (``losses``: total loss per iteration)."""

    checkpoint: Path
    grid: Path
    log_dir: Path
    losses: list[float] = field(default_factory=list)
    held_out: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0


class ViewTensors:
    """Views as network-ready tensors (uint8 RGB NCHW, float16 depth / MAX_DEPTH) for fast batching."""

    def __init__(self, views: ViewSet) -> None:
        self.rgb = torch.from_numpy(views.rgb).permute(0, 3, 1, 2).contiguous()
        depth = torch.from_numpy(views.depth).permute(0, 3, 1, 2) / MAX_DEPTH
        self.depth = depth.clamp_(0, 1).to(torch.float16).contiguous()

    def __len__(self) -> int:
        return len(self.rgb)

    def batch(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.rgb[idx].float().div_(255.0), self.depth[idx].float()


def twin_loss(
    model: TwinVAE, x_rgb: torch.Tensor, x_depth: torch.Tensor, kl_weight: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """Sum of both VAEs' losses and its parts for logging."""
    total, parts = 0.0, {}
    for name, vae, x in (("rgb", model.rgb, x_rgb), ("depth", model.depth, x_depth)):
        recon, mu, logvar = vae(x)
        loss, rec, kl = vae_loss(x, recon, mu, logvar, kl_weight)
        total = total + loss
        parts[f"{name}/recon"], parts[f"{name}/kl"] = rec.item(), kl.item()
    return total, parts


@torch.inference_mode()
def held_out_errors(model: TwinVAE, held: ViewTensors, train: ViewTensors, chunk: int = 256) -> dict[str, float]:
    """Mean squared error per pixel of mu-reconstructions of held-out views, and of the train mean image."""
    mean_rgb = train.rgb.float().mean(0, keepdim=True) / 255.0
    mean_depth = train.depth.float().mean(0, keepdim=True)
    sums = {"rgb_mse": 0.0, "rgb_mean_image_mse": 0.0, "depth_mse": 0.0, "depth_mean_image_mse": 0.0}
    for s in range(0, len(held), chunk):
        x_rgb, x_depth = held.batch(torch.arange(s, min(s + chunk, len(held))))
        pairs = (("rgb", model.rgb, x_rgb, mean_rgb), ("depth", model.depth, x_depth, mean_depth))
        for name, vae, x, mean in pairs:
            recon = vae.decode(vae.encode(x)[0])
            sums[f"{name}_mse"] += float((recon - x).pow(2).mean(dim=(1, 2, 3)).sum())
            sums[f"{name}_mean_image_mse"] += float((mean - x).pow(2).mean(dim=(1, 2, 3)).sum())
    return {k: v / len(held) for k, v in sums.items()}


def unlearnt(held_out: dict[str, float], iterations: int) -> list[str]:
    """What a VAE trained ``iterations`` iterations failed to learn: each part whose held-out error is no better
    than the training views' mean image. Its latents carry little of that part; more iterations (a larger
    preset) or another seed may do better (docs/studies.md)."""
    return [
        f"its held-out {part} error {held_out[f'{part}_mse']:.4f} is no better than the mean image's "
        f"{held_out[f'{part}_mean_image_mse']:.4f} after {iterations} iterations: its latents carry little {part} "
        "(a larger preset or another seed may learn it)"
        for part in ("rgb", "depth")
        if f"{part}_mse" in held_out and held_out[f"{part}_mse"] >= held_out[f"{part}_mean_image_mse"]
    ]


def initial_model(cfg: VAEConfig, init: str | Path | None) -> TwinVAE:
    """A fresh model, or the weights of ``init`` (fine-tuning, e.g. from another scene)."""
    torch.manual_seed(cfg.seed)
    model = TwinVAE(cfg)
    if init is not None:
        loaded, _ = load_model(init, expect=cfg)
        model.load_state_dict(loaded.state_dict())
    return model


def train_vae(
    bundle: SceneBundle,
    cfg: VAEConfig,
    views: ViewSet | None = None,
    out: Path | None = None,
    init: str | Path | None = None,
    progress: bool = True,
) -> TrainResult:
    """Train (or fine-tune from ``init``) the twin VAE of ``bundle`` and write checkpoint, grid and logs.

    The checkpoint is written atomically once training ends; every ``cfg.checkpoint_every`` iterations the state
    to resume from is saved beside it (``resume.py``), so a killed run started again goes on where it stopped.
    A NaN loss stops training with a TrainingError.
    """
    cfg = cfg.replace(scene_sha256=bundle.sha256)
    views = load_views(bundle, cfg.width) if views is None else views
    out = Path(out) if out is not None else vae_path(bundle, cfg.preset, cfg.nz)
    info = {"scene": bundle.name, "views": len(views)} | source_info(init)
    return fit_vae(cfg, views, out, bundle.name, f"scene {bundle.name!r}", info, init, progress)


def source_info(init: str | Path | None) -> dict[str, str | None]:
    """What a fine-tuned VAE's checkpoint records of the VAE it started from: its file under the data root
    (a scene's ``SCENE/vae/FILE``, a home set's ``vaes/FILE``; never a machine's path) and its sha256."""
    if not init:
        return {"init": None}
    path = Path(init)
    kept = 2 if path.parent.name == "vaes" else 3  # a home set's VAE: not the data root's folder name
    return {"init": "/".join(path.parts[-kept:]), "init_sha256": sha256_file(path)}


def train_vae_on_homes(bundles: list[SceneBundle], cfg: VAEConfig, out: Path, progress: bool = True) -> TrainResult:
    """One twin VAE on the union of several homes' collected views; its checkpoint's info records the homes
    (``homes``: scene name and sha256 each, in order) and its config no single scene."""
    views = concat_views([load_views(b, cfg.width) for b in bundles])
    homes = [{"scene": b.name, "sha256": b.sha256} for b in bundles]
    info = {"homes": homes, "views": len(views), "init": None}
    names = ", ".join(b.name for b in bundles)
    return fit_vae(cfg.replace(scene_sha256=""), views, Path(out), names, f"homes {names}", info, None, progress)


def resume_training(
    out: Path,
    cfg: VAEConfig,
    info: dict,
    views: int,
    model: TwinVAE,
    opt: torch.optim.Optimizer,
    gen: torch.Generator,
    result: TrainResult,
    progress: bool,
) -> int:
    """Restore an interrupted training of ``out`` (weights, optimizer, random states, losses) when its saved
    state matches; the first iteration to run (1 when starting afresh)."""
    state, note = load_resume_state(out, cfg, info, views)
    if note and progress:
        tqdm.write(f"vae {out.name}: {note}")
    if state is None:
        return 1
    model.load_state_dict(state.model)
    opt.load_state_dict(state.optimizer)
    gen.set_state(state.generator)
    torch.set_rng_state(state.rng)
    result.losses = list(state.losses)
    return state.iteration + 1


def fit_vae(
    cfg: VAEConfig,
    views: ViewSet,
    out: Path,
    title: str,
    label: str,
    info: dict,
    init: str | Path | None = None,
    progress: bool = True,
) -> TrainResult:
    """Train the twin VAE ``cfg`` on ``views`` into ``out``, with the checkpoint's ``info``; ``title`` names the
    views in the progress bar and the reconstruction grid, ``label`` in errors."""
    from torch.utils.tensorboard import SummaryWriter

    if views.rgb.shape[1:3] != (cfg.width, cfg.width):
        raise DatasetError(
            f"views are {views.rgb.shape[2]}x{views.rgb.shape[1]} px, preset {cfg.preset!r} "
            f"needs {cfg.width}x{cfg.width}"
        )
    train_views, held_views = views.split()
    if len(train_views) == 0 or len(held_views) == 0:
        raise TrainingError(
            f"dataset of {label} has {len(views)} views: too few to hold "
            f"some out (collect at least {HELD_OUT_EVERY} points)"
        )
    train, held = ViewTensors(train_views), ViewTensors(held_views)
    if init is not None and Path(init).expanduser().resolve() == out.resolve():
        raise CheckpointError(f"--init {init} is the output checkpoint itself; pass --out for the new one")
    model = initial_model(cfg, init)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    gen = torch.Generator().manual_seed(cfg.seed)
    log_dir = out.parent / "tb" / out.stem
    grid = out.with_name(f"{out.stem}_recon.png")
    result = TrainResult(checkpoint=out, grid=grid, log_dir=log_dir)
    first = resume_training(out, cfg, info, len(views), model, opt, gen, result, progress)
    start, running = time.time(), math.nan
    with (
        SummaryWriter(log_dir=str(log_dir)) as writer,
        tqdm(
            total=cfg.iterations, initial=first - 1, desc=f"vae {title} {cfg.preset}", unit="it", disable=not progress
        ) as bar,
    ):
        for it in range(first, cfg.iterations + 1):
            x_rgb, x_depth = train.batch(torch.randint(len(train), (cfg.batch_size,), generator=gen))
            loss, parts = twin_loss(model, x_rgb, x_depth, cfg.kl_weight)
            value = loss.item()
            if not math.isfinite(value):
                raise TrainingError(
                    f"loss became {value} at iteration {it} (lr {cfg.lr}); training stopped, "
                    f"the last checkpoint {out} (if any) is intact"
                )
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            result.losses.append(value)
            running = value if math.isnan(running) else 0.95 * running + 0.05 * value
            bar.set_postfix(loss=f"{running:.1f}", refresh=False)
            bar.update(1)
            if it % LOG_EVERY == 0 or it == 1:
                writer.add_scalar("loss/total", value, it)
                for k, v in parts.items():
                    writer.add_scalar(f"loss/{k}", v, it)
            if it % cfg.checkpoint_every == 0 or it == cfg.iterations:
                result.held_out = held_out_errors(model, held, train)
                for k, v in result.held_out.items():
                    writer.add_scalar(f"held_out/{k}", v, it)
            if it == cfg.iterations:  # only a finished model at ``out``: "the file exists" means "trained"
                save_checkpoint(out, model, {**info, "iteration": it, "held_out": result.held_out})
                discard_resume_state(out)
            elif it % cfg.checkpoint_every == 0:
                state = ResumeState(
                    it, model.state_dict(), opt.state_dict(), gen.get_state(), torch.get_rng_state(), result.losses
                )
                save_resume_state(out, cfg, info, len(views), state)
    result.seconds = time.time() - start
    for line in unlearnt(result.held_out, cfg.iterations):
        tqdm.write(f"warning: VAE {out}: {line}")
    pick = np.linspace(0, len(held) - 1, 8).round().astype(np.int64)
    save_recon_grid(grid, model, *held.batch(torch.from_numpy(pick)), title=f"{title} {cfg.preset}")
    return result
