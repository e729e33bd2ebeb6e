"""The fixed registry of agent kinds: a submission names a kind, never code.

Each kind maps to the import path (``module:function``) of a factory
``factory(env, manifest: dict, ctx: dict) -> agent`` (``ctx``: checkpoint, weights, folder, device,
data_root; see ``leaderboard.adapters``) whose agent has ``act(obs) -> LongTensor (N,)`` and
``reset(done_mask)``; ``obs`` also carries the agent pose ``positions`` (N, 2) and ``yaw`` (N,).
The evaluation child process imports the factory the parent's registry names. Tests may register
extra kinds from an importable module.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .errors import LeaderboardError


@dataclass(frozen=True)
class AgentKind:
    name: str
    factory: str  # "module:function"
    needs_weights: bool
    visual: bool = True  # False: the agent never looks at rgb/depth, so its episodes are played unrendered
    seeded: bool = True  # False: the manifest's seed does not change what the agent does (not part of its identity)
    check: str | None = None  # "module:function" ``check(weights, path)``: refuses a checkpoint before any model


_REGISTRY: dict[str, AgentKind] = {
    "random": AgentKind("random", "leaderboard.adapters:random_agent", False, visual=False),
    "oracle": AgentKind("oracle", "leaderboard.adapters:oracle_agent", False, visual=False, seeded=False),
    "policy": AgentKind("policy", "leaderboard.adapters:policy_agent", True,
                        check="leaderboard.adapters:check_policy_checkpoint"),
}


def register_kind(name: str, factory: str, needs_weights: bool = False) -> None:
    """Add an agent kind (for tests and extensions); ``factory`` is an importable ``module:function``."""
    if ":" not in factory:
        raise LeaderboardError(f"agent factory {factory!r} must be 'module:function'")
    _REGISTRY[name] = AgentKind(name, factory, needs_weights)


def unregister_kind(name: str) -> None:
    if name in ("random", "oracle", "policy"):
        raise LeaderboardError(f"agent kind {name!r} is built in")
    _REGISTRY.pop(name, None)


def agent_kinds() -> list[str]:
    return sorted(_REGISTRY)


def get_kind(name: str) -> AgentKind:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise LeaderboardError(f"unknown agent kind {name!r}; known: {agent_kinds()}") from None


def needs_weights(name: str) -> bool:
    return get_kind(name).needs_weights


def resolve(path: str) -> Callable[..., Any]:
    """Import ``module:attr``."""
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)
