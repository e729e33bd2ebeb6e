"""``benchmark run --trained-by RUN``: test a finished run's policy on another benchmark without training it again.

A run that differs from a finished one only in the benchmark it is tested on (and its name) trains the same
policy: training is seeded and reads the same files, so it repeats bit for bit (checked on the gibson-v2 and
generalisation studies' PointNav runs, whose checkpoints agree to the last bit). Such a run takes the finished
run's last checkpoint (its training state with it: history, curriculum, episode counts) and only evaluates.

The reuse is checked, never assumed: every setting but ``name`` and ``benchmark`` must be the same, and so must
the bytes of the prepared files (scene, VAE, training episodes; each home's for a multi-home run; the ``--init``
checkpoint of a fine-tune). The run's config, metrics and manifest name the run it reused.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from agents.policy import latest_checkpoint
from astarnav_core.atomic import atomic_file
from astarnav_core.errors import AstarNavError
from benchmark.run_config import RunConfig, load_run_config
from benchmark.rundir import run_path
from curricula import uses_scale
from scene_import.pins import sha256_file

UNCHECKED = ("name", "benchmark")  # the settings a reusing run may change


def resolve_trained_by(value: str, root: Path) -> Path:
    """``--trained-by``: a finished run folder (a path, or a run name in this data root), resolved."""
    p = Path(value).expanduser()
    run_dir = p if p.is_dir() else run_path(root, value)
    if not (run_dir / "config.json").is_file():
        raise AstarNavError(
            f"--trained-by {value!r}: neither a run folder nor a run name here (no {run_dir / 'config.json'})"
        )
    if not (run_dir / "metrics.json").is_file() or latest_checkpoint(run_dir / "checkpoints") is None:
        raise AstarNavError(f"--trained-by {value!r}: the run has not finished (no metrics.json and checkpoint)")
    return run_dir.resolve()


def unchecked(curriculum: str) -> tuple[str, ...]:
    """The settings that do not decide the training of a ``curriculum`` run: ``UNCHECKED``, and the preset's
    curriculum scale where the curriculum's goals do not depend on it (PointNav, WP-N: ``curricula.uses_scale``)."""
    return UNCHECKED if uses_scale(curriculum) else (*UNCHECKED, "curriculum_scale")


def same_settings(cfg: RunConfig, other: RunConfig) -> list[str]:
    """The settings (by option name, the preset's as one) in which two runs would train differently (what counts
    is decided by ``cfg``'s curriculum: ``other``'s may be one this process does not know)."""
    ignored = unchecked(cfg.curriculum)
    mine, theirs = cfg.settings(), other.settings()
    differ = [k for k in mine if k not in ignored and mine[k] != theirs[k]]
    presets_differ = _preset_numbers(cfg, ignored) != _preset_numbers(other, ignored)
    return differ + (["preset"] if presets_differ and "preset" not in differ else [])


def _preset_numbers(cfg: RunConfig, ignored: tuple[str, ...]) -> dict[str, Any]:
    """The preset as a dict, less the preset numbers in ``ignored`` (its own name is compared as ``preset``)."""
    skip = set(ignored) - set(UNCHECKED)
    return {k: v for k, v in cfg.preset.to_dict().items() if k not in skip}


def _homes(cfg: RunConfig) -> tuple[dict[str, Any], ...]:
    """Each training home's prepared files (a one-home run's are the config's own fields)."""
    return cfg.homes or ({"scene": cfg.scene, "sha256": cfg.scene_sha256, "train_episodes": cfg.train_episodes},)


def _files(cfg: RunConfig) -> dict[str, str | None]:
    """The prepared files whose bytes decide training, by what they are."""
    out: dict[str, str | None] = {"VAE": cfg.vae, "--init checkpoint": cfg.init}
    return out | {f"{h['scene']} training episodes": h.get("train_episodes") for h in _homes(cfg)}


def _digest(path: str | None) -> str | None:
    return sha256_file(Path(path)) if path else None


def check_same_training(cfg: RunConfig, source: RunConfig, source_dir: Path) -> None:
    """Refuse a reuse whose settings or prepared files differ from the finished run's, naming what differs."""
    where = f"--trained-by {source_dir.name}"
    differ = same_settings(cfg, source)
    if differ:
        raise AstarNavError(f"{where}: it trained with other {', '.join(differ)} ({source_dir / 'config.json'})")
    if [(h["scene"], h.get("sha256")) for h in _homes(cfg)] != [(h["scene"], h.get("sha256")) for h in _homes(source)]:
        raise AstarNavError(f"{where}: its homes' scene files are not this run's")
    mine, theirs = _files(cfg), _files(source)
    for what, path in mine.items():
        if _digest(path) != _digest(theirs.get(what)):
            raise AstarNavError(f"{where}: its {what} is not this run's ({theirs.get(what)} against {path})")


def adopt_training(run_dir: Path, cfg: RunConfig) -> Path | None:
    """Copy the ``cfg.trained_by`` run's last checkpoint into ``run_dir`` once it is checked to train the same;
    returns the copy (None: the run already has checkpoints, e.g. when resumed after the copy)."""
    if not cfg.trained_by or latest_checkpoint(run_dir / "checkpoints") is not None:
        return None
    source_dir = Path(cfg.trained_by)
    source = load_run_config(source_dir / "config.json")
    check_same_training(cfg, source, source_dir)
    last = latest_checkpoint(source_dir / "checkpoints")
    if last is None:
        raise AstarNavError(f"--trained-by {source_dir.name}: its checkpoints are gone")
    target = run_dir / "checkpoints" / last.name
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(last, "rb") as src, atomic_file(target) as dst:
        shutil.copyfileobj(src, dst)
    return target


def reuse_note(cfg: RunConfig) -> dict[str, Any]:
    """``{"trained_by": NAME}`` for a run that reused another's training (metrics and manifest), else {}."""
    return {"trained_by": Path(cfg.trained_by).name} if cfg.trained_by else {}
