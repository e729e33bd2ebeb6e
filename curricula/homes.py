"""One curriculum over several homes: each home keeps its own curriculum (its navmap, A* planner and waypoints) and
every finished episode, whichever home played it, is counted by all of them, so the stage is the one the episode
count over all homes gives, the same in every home."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .errors import CurriculumError
from .providers import Curriculum


class HomeCurricula:
    """The trainer's curriculum for a multi-home run; ``homes[h]`` is home ``h``'s goal provider.

    ``episode_done``, ``state_dict`` and ``load_state_dict`` act on every home's curriculum; ``stage``,
    ``stage_info`` and ``episodes`` read the first home's, which every home shares. It is no goal provider: the
    homes' envs each take their own ``homes[h]``."""

    def __init__(self, homes: Sequence[Curriculum]) -> None:
        if not homes:
            raise CurriculumError("a multi-home curriculum needs at least one home")
        names = {c.name for c in homes}
        configs = [c.config() for c in homes]
        if len(names) != 1 or any(c != configs[0] for c in configs):
            raise CurriculumError(f"the homes' curricula differ ({sorted(names)}, {configs}): one schedule for all")
        self.homes = list(homes)
        self.name = self.homes[0].name

    def episode_done(self, success: bool) -> None:
        """One finished training episode, in any home: every home's schedule advances."""
        for cur in self.homes:
            cur.episode_done(success)

    def stage_info(self) -> dict[str, Any]:
        return self.homes[0].stage_info() | {"homes": len(self.homes)}

    def state_dict(self) -> dict[str, Any]:
        """The shared schedule's state (every home's is the same) and the number of homes."""
        return self.homes[0].state_dict() | {"homes": len(self.homes)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume every home from ``state_dict()`` output; a state of another home count is an error."""
        if not isinstance(state, dict) or state.get("homes") != len(self.homes):
            found = state.get("homes") if isinstance(state, dict) else state
            raise CurriculumError(f"curriculum state is for {found!r} homes, not {len(self.homes)}")
        own = {k: v for k, v in state.items() if k != "homes"}
        for cur in self.homes:
            cur.load_state_dict(own)

    @property
    def episodes(self) -> int:
        """Finished training episodes over all homes."""
        return self.homes[0].episodes

    def stage(self) -> int:
        return self.homes[0].stage()

    def final_stage(self) -> int | None:
        """The shared schedule's stage of the final goal alone (every home's is the same)."""
        return self.homes[0].final_stage()

    def final_goal_from(self) -> int | None:
        """The shared schedule's first episode of the final goal alone."""
        return self.homes[0].final_goal_from()

    @property
    def scale(self) -> float:
        """The shared schedule's episode scale."""
        return self.homes[0].scale
