"""Submissions: a weights-only checkpoint plus a JSON manifest, loaded without ever running code from them.

A run folder holds ``manifest.json`` naming its checkpoint (relative path) and optional artifacts
(training curve and trajectory PNGs); a bare checkpoint ``X.pt`` / ``X.safetensors`` takes its manifest
from ``X.json`` beside it or from ``--manifest``. Baselines without weights (random, oracle) are
submitted as a manifest alone; their identity is the hash of the manifest fields that change their actions
(kind, code version, extra; seed and sensor where they matter).
"""

from __future__ import annotations

import hashlib
import json
import pickle
import zipfile
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from astarnav_core.atomic import write_json
from astarnav_core.errors import AstarNavError
from astarnav_core.paths import check_name
from scene_import.bundle import sha256_file

from .errors import SubmissionRefused
from .registry import agent_kinds, get_kind, needs_weights, resolve

MANIFEST_NAME = "manifest.json"
CHECKPOINT_SUFFIXES = (".pt", ".pth", ".safetensors")


@dataclass
class Manifest:
    """What a submission claims about itself; ``agent_kind`` must be a registered kind."""

    agent_kind: str
    preset: str = "cpu"
    vae: str | None = None
    curriculum: str | None = None
    training_steps: int = 0
    wall_time_s: float = 0.0
    seed: int = 0
    code_version: str = ""
    sensor_width: int = 64
    sensor_height: int = 64
    checkpoint: str | None = None
    artifacts: dict[str, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    eval_waypoints: int = 0  # WP-N agents: tested with N A* waypoints (the paper's protocol), ranked apart
    inputs: str = "default"  # the policy's input profile (agents.policy.inputs): "default" or "paper"; a label
    trained_on: list[str] = field(default_factory=list)  # the homes it trained in (a label; baselines: none)

    MAX_WAYPOINTS = 10

    _TYPES = {
        "agent_kind": str,
        "preset": str,
        "training_steps": int,
        "wall_time_s": (int, float),
        "seed": int,
        "code_version": str,
        "sensor_width": int,
        "sensor_height": int,
        "eval_waypoints": int,
        "inputs": str,
    }

    @classmethod
    def from_dict(cls, d: Any, where: str) -> Manifest:
        """Validate a parsed manifest; raises SubmissionRefused naming ``where`` and the bad field."""
        if not isinstance(d, dict):
            raise SubmissionRefused(f"{where}: a manifest is a JSON object, got {type(d).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise SubmissionRefused(f"{where}: unknown manifest fields {unknown}; known: {sorted(known)}")
        if "agent_kind" not in d:
            raise SubmissionRefused(f"{where}: manifest has no 'agent_kind' (one of {agent_kinds()})")
        for key, typ in cls._TYPES.items():
            if key in d and (not isinstance(d[key], typ) or isinstance(d[key], bool)):
                raise SubmissionRefused(f"{where}: manifest field {key!r} = {d[key]!r} is not a {typ}")
        for key in ("vae", "curriculum", "checkpoint"):
            if d.get(key) is not None and not isinstance(d[key], str):
                raise SubmissionRefused(f"{where}: manifest field {key!r} = {d[key]!r} is not a string or null")
        m = cls(**d)
        if m.agent_kind not in agent_kinds():
            raise SubmissionRefused(f"{where}: unknown agent kind {m.agent_kind!r}; known: {agent_kinds()}")
        if m.training_steps < 0 or m.wall_time_s < 0:
            raise SubmissionRefused(f"{where}: training_steps and wall_time_s must be >= 0")
        if not (8 <= m.sensor_width <= 1024 and 8 <= m.sensor_height <= 1024):
            raise SubmissionRefused(f"{where}: sensor size {m.sensor_width}x{m.sensor_height} is out of 8..1024")
        if m.eval_waypoints != 0 and not 2 <= m.eval_waypoints <= cls.MAX_WAYPOINTS:
            raise SubmissionRefused(
                f"{where}: eval_waypoints = {m.eval_waypoints} must be 0 (the final goal "
                f"alone) or 2..{cls.MAX_WAYPOINTS} (a WP-N agent's A* waypoints)"
            )
        _check_homes(m.trained_on, where)
        if not isinstance(m.artifacts, dict) or not all(isinstance(v, str) for v in m.artifacts.values()):
            raise SubmissionRefused(f"{where}: manifest 'artifacts' must map names to relative paths")
        return m

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def save(self, path: str | Path) -> Path:
        write_json(Path(path), self.to_dict())
        return Path(path)


def _check_homes(homes: Any, where: str) -> None:
    """``trained_on`` is a list of scene names (shown on the board as they are)."""
    if not isinstance(homes, list) or not all(isinstance(h, str) for h in homes):
        raise SubmissionRefused(f"{where}: manifest 'trained_on' = {homes!r} must be a list of scene names")
    try:
        for home in homes:
            check_name(home, "scene name in the manifest's 'trained_on'")
    except AstarNavError as exc:
        raise SubmissionRefused(f"{where}: {exc}") from None


@dataclass
class Submission:
    """A validated submission: manifest, checkpoint file (or none), identity hash and its folder."""

    manifest: Manifest
    checkpoint: Path | None
    sha256: str
    folder: Path

    def artifact(self, key: str) -> Path | None:
        """An artifact file named by the manifest, if it exists inside the submission folder."""
        rel = self.manifest.artifacts.get(key)
        if not rel:
            return None
        p = (self.folder / rel).resolve()
        if self.folder.resolve() not in p.parents or not p.is_file():
            return None
        return p


def load_weights(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint as plain tensors and containers only (``weights_only=True`` or safetensors).

    A pickle that would construct anything else (a ``__reduce__`` calling code) is refused before it runs.
    """
    import torch

    path = Path(path)
    if path.suffix == ".safetensors":
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            return load_file(str(path))
        except (SafetensorError, OSError, ValueError) as exc:
            raise SubmissionRefused(f"{path}: not a valid safetensors file ({exc})") from exc
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except OSError as exc:  # torch's reader on a truncated or damaged zip: "[Errno 22] Invalid argument"
        raise SubmissionRefused(
            f"{path}: cannot read the checkpoint, it is truncated or damaged ({exc}); copy it again or "
            "submit another checkpoint"
        ) from exc
    except (
        pickle.UnpicklingError,
        RuntimeError,
        EOFError,
        zipfile.BadZipFile,
        ValueError,
        TypeError,
        AttributeError,
        ImportError,
        IndexError,
        KeyError,
        UnicodeDecodeError,
    ) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SubmissionRefused(f"{path}: refused, not a weights-only checkpoint ({first[:300]})") from exc
    if not isinstance(obj, dict):
        raise SubmissionRefused(f"{path}: a checkpoint must hold a dict of tensors, got {type(obj).__name__}")
    return obj


def _read_manifest(path: Path) -> Manifest:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SubmissionRefused(f"{path}: cannot read the manifest ({exc})") from exc
    return Manifest.from_dict(data, str(path))


def _manifest_identity(m: Manifest) -> str:
    """A weightless agent's identity: what changes its actions (its code version, the seed only if seeded, the sensor
    only if visual)."""
    kind = get_kind(m.agent_kind)
    ident: dict[str, Any] = {"agent_kind": m.agent_kind, "code_version": m.code_version, "extra": m.extra}
    if kind.seeded:
        ident["seed"] = m.seed
    if kind.visual:
        ident.update(sensor_width=m.sensor_width, sensor_height=m.sensor_height)
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()


def load_submission(target: str | Path, manifest: str | Path | None = None) -> Submission:
    """Resolve a run folder, a checkpoint or a manifest file into a validated Submission."""
    target = Path(target).expanduser()
    if not target.exists():
        raise SubmissionRefused(f"submission not found: {target}")
    if target.is_dir():
        mpath = Path(manifest) if manifest else target / MANIFEST_NAME
        folder, ckpt = target, None
    elif target.suffix == ".json":
        mpath, folder, ckpt = Path(manifest) if manifest else target, target.parent, None
    elif target.suffix in CHECKPOINT_SUFFIXES:
        mpath = Path(manifest) if manifest else target.with_suffix(".json")
        folder, ckpt = target.parent, target
    else:
        raise SubmissionRefused(
            f"{target}: expected a run folder, a manifest .json or a checkpoint ({', '.join(CHECKPOINT_SUFFIXES)})"
        )
    if not mpath.is_file():
        raise SubmissionRefused(
            f"{mpath}: manifest not found (a submission needs one beside its checkpoint or given with --manifest)"
        )
    m = _read_manifest(mpath)
    if ckpt is None and m.checkpoint:
        ckpt = (folder / m.checkpoint).resolve()
        if folder.resolve() not in ckpt.parents:
            raise SubmissionRefused(f"{mpath}: checkpoint {m.checkpoint!r} lies outside the submission folder")
        if not ckpt.is_file():
            raise SubmissionRefused(f"{mpath}: checkpoint {ckpt} not found")
    if ckpt is None:
        if needs_weights(m.agent_kind):
            raise SubmissionRefused(f"{mpath}: agent kind {m.agent_kind!r} needs a checkpoint")
        return Submission(m, None, _manifest_identity(m), folder)
    weights = load_weights(ckpt)  # refuse unsafe or malformed files before anything else sees them
    check = get_kind(m.agent_kind).check
    if check:
        resolve(check)(weights, ckpt)  # the kind's schema (class names, config keys), before any model is built
    return Submission(m, ckpt.resolve(), sha256_file(ckpt), folder)
