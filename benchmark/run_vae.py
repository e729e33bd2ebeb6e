"""The frozen VAE a run's policy reads: the scene's own, or, for a policy fine-tuned on another home (the paper's
TL-SWP), the source run's VAE fine-tuned on this home.

The paper: "The VAE is fine-tuned for Pleasant using the pre-trained VAE weights from Quantico", and the policy
is fine-tuned on its latents. A policy trained on one VAE's latents cannot read another VAE trained from scratch
(its latent axes are arbitrary), so a run with ``--init`` on another scene gets
``<scene>/vae/<vae_name>-from-<source scene>.safetensors``, fine-tuned from the source run's VAE and made once.

A run of several homes (``--scenes``) reads one VAE trained on the union of its homes' views, at
``<data_root>/vaes/<vae_name>-<homes label>.safetensors``; its checkpoint records the homes (name and sha256), and a
run whose homes differ from them is refused (``--rebuild`` trains it again on the run's homes).
"""

from __future__ import annotations

import json
from pathlib import Path

from tqdm import tqdm

from agents.perception import TwinEncoder, collect, make_config, read_vae_info, train_vae, train_vae_on_homes, vae_path
from agents.perception.checkpoint import unfinished
from agents.perception.resume import discard_resume_state
from agents.perception.train import unlearnt
from astarnav_core.errors import AstarNavError
from benchmark.presets import ExperimentPreset
from benchmark.scene_spec import scenes_label
from scene_import import SceneBundle


class VAEHomesMismatch(AstarNavError):
    """A shared VAE trained on other homes than the run's."""


def source_vae(init: str | None) -> Path | None:
    """The VAE of the run whose checkpoint ``init`` is (its config.json ``vae``); None for a checkpoint outside a
    run folder or without one."""
    if not init:
        return None
    cfg_path = Path(init).parent.parent / "config.json"  # <run>/checkpoints/model_<it>.pt
    try:
        vae = json.loads(cfg_path.read_text()).get("vae")
    except (OSError, ValueError):
        return None
    return Path(vae) if vae and Path(vae).is_file() else None


def run_vae_path(bundle: SceneBundle, preset: ExperimentPreset, source: Path | None) -> Path:
    """Where the run's VAE lives: the scene's preset VAE, or the fine-tuned copy of another scene's ``source``."""
    own = vae_path(bundle, preset.vae_name)
    if source is None:
        return own
    if source.parent.parent == bundle.path:  # the same scene's VAE: as it is
        return source
    # a scene's VAE (<scene>/vae/NAME) is named by its scene, a multi-home run's shared one (vaes/NAME) by itself
    origin = source.parent.parent.name if source.parent.name == "vae" else source.stem
    return own.with_name(f"{preset.vae_name}-from-{origin}.safetensors")


def prepare_vae(
    bundle: SceneBundle, preset: ExperimentPreset, source: Path | None = None, rebuild: bool = False
) -> tuple[Path, TwinEncoder]:
    """The run's VAE, collected and trained (fine-tuned from ``source`` when it is another scene's) when missing
    or ``rebuild``; refuses a VAE of another width or scene."""
    path = run_vae_path(bundle, preset, source)
    if needs_training(path, rebuild):
        cfg = make_config(preset.vae_preset, **preset.vae_overrides.given())
        collect(bundle, cfg.width, cfg.points, seed=cfg.seed)
        train_vae(bundle, cfg, out=path, init=source)  # warns of a part it did not learn
    else:
        warn_unlearnt(path)
    encoder = load_checked(path, preset)
    if encoder.config.scene_sha256 and encoder.config.scene_sha256 != bundle.sha256:
        raise AstarNavError(
            f"VAE {path} was trained on another scene (sha256 {encoder.config.scene_sha256[:12]}, "
            f"scene {bundle.name!r} is {bundle.sha256[:12]})"
        )
    return path, encoder


def needs_training(path: Path, rebuild: bool) -> bool:
    """Whether the VAE at ``path`` is to be trained: missing, ``rebuild`` (which also forgets an unfinished
    training's state), or a checkpoint of an interrupted training written before those were kept apart (said)."""
    if rebuild:
        discard_resume_state(path)
        return True
    if not path.is_file():
        return True
    why = unfinished(path)
    if why:
        tqdm.write(f"VAE {path}: {why}; training it again")
    return bool(why)


def warn_unlearnt(path: Path) -> list[str]:
    """Warn (and return the lines) when the trained VAE a run is about to read learnt a part no better than the
    mean image, as its training did: every run on it inherits latents that carry little of that part."""
    info = read_vae_info(path)
    lines = [f"warning: VAE {path}: {line}" for line in unlearnt(info.get("held_out") or {}, info.get("iteration", 0))]
    for line in lines:
        tqdm.write(line)
    return lines


def load_checked(path: Path, preset: ExperimentPreset) -> TwinEncoder:
    """The VAE at ``path``, refused when it encodes another resolution than the preset renders."""
    encoder = TwinEncoder.load(path, use_mu=preset.policy_use_mu)
    if int(encoder.config.width) != preset.sensor:
        raise AstarNavError(
            f"VAE {path} encodes {encoder.config.width}px views but preset {preset.name!r} "
            f"renders {preset.sensor}px: delete it or pick the matching preset"
        )
    return encoder


def shared_vae_path(root: Path, preset: ExperimentPreset, scenes: tuple[str, ...]) -> Path:
    """Where the VAE of a run's several homes lives: ``<root>/vaes/<vae_name>-<homes label>.safetensors``."""
    return Path(root) / "vaes" / f"{preset.vae_name}-{scenes_label(scenes)}.safetensors"


def homes_difference(recorded: list[dict], bundles: list[SceneBundle]) -> str:
    """How a VAE's recorded homes differ from ``bundles`` ('' when they are the same, in the same order)."""
    have = {h.get("scene"): h.get("sha256") for h in recorded}
    want = {b.name: b.sha256 for b in bundles}
    parts = [f"{n} is not among them" for n in want if n not in have]
    parts += [f"it has {n}, the run does not" for n in have if n not in want]
    parts += [
        f"{n} changed since (sha256 {str(have[n])[:12]}, now {want[n][:12]})"
        for n in want
        if n in have and have[n] != want[n]
    ]
    if not parts and list(have) != list(want):
        parts.append(f"its homes are in another order ({', '.join(map(str, have))})")
    return "; ".join(parts)


def prepare_shared_vae(
    bundles: list[SceneBundle], root: Path, preset: ExperimentPreset, rebuild: bool = False
) -> tuple[Path, TwinEncoder]:
    """The VAE of several homes: each home's views collected as for one home, one VAE trained on their union
    (when missing, or ``rebuild``); one of other homes is refused, naming the difference and ``--rebuild``."""
    path = shared_vae_path(root, preset, tuple(b.name for b in bundles))
    if needs_training(path, rebuild):
        cfg = make_config(preset.vae_preset, **preset.vae_overrides.given())
        for bundle in bundles:
            collect(bundle, cfg.width, cfg.points, seed=cfg.seed)
        train_vae_on_homes(bundles, cfg, path)
    else:
        warn_unlearnt(path)
    diff = homes_difference(list(read_vae_info(path).get("homes") or []), bundles)
    if diff:
        raise VAEHomesMismatch(
            f"VAE {path} was trained on other homes than the run's ({diff}): pass --rebuild to train it again on "
            "the run's homes"
        )
    return path, load_checked(path, preset)
