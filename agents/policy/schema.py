"""The schema of a policy checkpoint's config: class names come from this package, never from the file.

A checkpoint's ``infos`` names its actor (``actor_cfg``, with ``distribution_cfg``), the model signature and the
goal encoding. rsl-rl imports and calls whatever ``class_name`` it is given, so a checkpoint is checked against
this schema before any model is built, and the constructor options handed on are rebuilt from the checked values
with the package's own class names (``MODEL_CLASS``, ``DISTRIBUTION_CLASS``). Anything else (a foreign class name,
an unknown key, a value of the wrong type or out of range) is refused with the key's dotted name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .config import DISTRIBUTION_CLASS, MODEL_CLASS, SHARED_ACTOR_CLASS
from .errors import CheckpointMismatch
from .vecenv import GOAL_ENCODINGS

ACTIVATIONS = (
    "elu",
    "selu",
    "relu",
    "crelu",
    "lrelu",
    "tanh",
    "sigmoid",
    "softplus",
    "gelu",
    "swish",
    "mish",
    "identity",
)  # rsl-rl's fixed table of torch.nn activations
MAX_WIDTH = 8192


def _int(lo: int, hi: int) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi


def _dims(v: Any) -> bool:
    return isinstance(v, list) and 0 < len(v) <= 8 and all(_int(1, MAX_WIDTH)(d) for d in v)


def _one_of(*choices: Any) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, str) and v in choices


# key -> (check, what a valid value is); the ``class_name`` keys accept only the package's own classes
ACTOR_SCHEMA: dict[str, tuple[Callable[[Any], bool], str]] = {
    "class_name": (_one_of(MODEL_CLASS, SHARED_ACTOR_CLASS), f"{MODEL_CLASS!r} or {SHARED_ACTOR_CLASS!r}"),
    "trunk_dims": (_dims, f"a list of 1-8 ints in 1..{MAX_WIDTH}"),
    "hidden_dims": (_dims, f"a list of 1-8 ints in 1..{MAX_WIDTH}"),
    "activation": (_one_of(*ACTIVATIONS), f"one of {', '.join(ACTIVATIONS)}"),
    "rnn_type": (_one_of("lstm", "gru"), "'lstm' or 'gru'"),
    "rnn_hidden_dim": (_int(1, MAX_WIDTH), f"an int in 1..{MAX_WIDTH}"),
    "rnn_num_layers": (_int(1, 8), "an int in 1..8"),
    "obs_normalization": (lambda v: isinstance(v, bool), "true or false"),
    "goal_dims": (_int(0, 64), "an int in 0..64"),
    "latent_groups": (_int(0, 64), "an int in 0..64"),
    "goal_embed_dim": (_int(0, MAX_WIDTH), f"an int in 0..{MAX_WIDTH}"),
    "distribution_cfg": (lambda v: isinstance(v, dict), "an object"),
}
DISTRIBUTION_SCHEMA: dict[str, tuple[Callable[[Any], bool], str]] = {
    "class_name": (_one_of(DISTRIBUTION_CLASS), repr(DISTRIBUTION_CLASS)),
    "num_categories": (_int(2, 16), "an int in 2..16"),
}
SIGNATURE_SCHEMA: dict[str, tuple[Callable[[Any], bool], str]] = {
    "obs_dim": (_int(1, 1 << 16), "an int in 1..65536"),
    "num_categories": (_int(2, 16), "an int in 2..16"),
    "trunk_dims": (_dims, f"a list of 1-8 ints in 1..{MAX_WIDTH}"),
    "rnn_hidden_dim": (_int(1, MAX_WIDTH), f"an int in 1..{MAX_WIDTH}"),
    "head_dims": (_dims, f"a list of 1-8 ints in 1..{MAX_WIDTH}"),
    "goal_dims": (_int(0, 64), "an int in 0..64"),
    "latent_groups": (_int(0, 64), "an int in 0..64"),
    "goal_embed_dim": (_int(0, MAX_WIDTH), f"an int in 0..{MAX_WIDTH}"),
    "shared_trunk": (lambda v: isinstance(v, bool), "true or false"),
}
ENV_CFG_SCHEMA: dict[str, tuple[Callable[[Any], bool], str]] = {
    "goal_encoding": (_one_of(*GOAL_ENCODINGS), f"one of {', '.join(GOAL_ENCODINGS)}"),
}
REQUIRED_ACTOR = tuple(k for k in ACTOR_SCHEMA if k not in ("goal_dims", "latent_groups", "goal_embed_dim"))


def _check(
    obj: Any,
    schema: dict[str, tuple[Callable[[Any], bool], str]],
    where: str,
    source: str,
    required: tuple[str, ...] = (),
) -> dict[str, Any]:
    """``obj`` if it is a dict whose keys are all in ``schema``, each value valid; else CheckpointMismatch."""
    if not isinstance(obj, dict):
        raise CheckpointMismatch(f"checkpoint {source}: {where} must be an object, got {type(obj).__name__}")
    for key, (check, what) in schema.items():  # class names first: they are what an attack changes
        if key in obj and not check(obj[key]):
            raise CheckpointMismatch(
                f"checkpoint {source}: {where}.{key} = {str(obj[key])[:200]!r} is not {what}; "
                "refused before building any model"
            )
    for key in obj:
        if key not in schema:
            raise CheckpointMismatch(
                f"checkpoint {source}: unknown key {where}.{str(key)[:100]} (the schema allows "
                f"{', '.join(schema)}); refused before building any model"
            )
    for key in required:
        if key not in obj:
            raise CheckpointMismatch(f"checkpoint {source}: {where}.{key} is missing")
    return obj


def checked_infos(infos: Any, source: str) -> dict[str, Any]:
    """Validate a policy checkpoint's ``infos`` (actor_cfg, signature, env_cfg); returns it unchanged."""
    if not isinstance(infos, dict) or "actor_cfg" not in infos or "signature" not in infos:
        raise CheckpointMismatch(f"checkpoint {source} is not a navigation-policy checkpoint (no actor config)")
    actor = _check(infos["actor_cfg"], ACTOR_SCHEMA, "infos.actor_cfg", source, REQUIRED_ACTOR)
    _check(
        actor["distribution_cfg"],
        DISTRIBUTION_SCHEMA,
        "infos.actor_cfg.distribution_cfg",
        source,
        tuple(DISTRIBUTION_SCHEMA),
    )
    _check(infos["signature"], SIGNATURE_SCHEMA, "infos.signature", source, ("obs_dim",))
    _check(infos.get("env_cfg") or {}, ENV_CFG_SCHEMA, "infos.env_cfg", source)
    return infos


def actor_kwargs(infos: dict[str, Any]) -> dict[str, Any]:
    """PaperRNNModel keyword options from checked ``infos``: the package's class names, the file's numbers."""
    cfg = infos["actor_cfg"]
    kwargs = {
        k: (list(v) if isinstance(v, list) else v)
        for k, v in cfg.items()
        if k not in ("class_name", "distribution_cfg")
    }
    kwargs["distribution_cfg"] = {
        "class_name": DISTRIBUTION_CLASS,
        "num_categories": int(cfg["distribution_cfg"]["num_categories"]),
    }
    return kwargs
