"""What each home of a multi-home run costs: its latent cache (poses, bytes, build time) and its goal fields (the
final-goal LRU, the waypoint-window LRU and the agents' field stack), and the check that all homes fit in memory.

The figures are upper bounds of what training holds per home: a home's final-goal fields are at most one per
training episode (capped by the env's LRU), its waypoint windows at most the LRU's byte bound.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from agents.perception.latent_cache import PARTS
from agents.perception.lattice import Lattice, LatticeSpec
from agents.policy.cached_env import FIELD_CAPACITY, WAYPOINT_BYTES
from astarnav_core.errors import AstarNavError
from curricula.schedules import MAX_WAYPOINTS
from scene_import import SceneBundle
from tasks.goal_fields import WAYPOINT_CACHE_BYTES

MEMINFO = Path("/proc/meminfo")
HEADROOM = 0.8  # the share of the memory available at start that the homes may take (the rest: PPO, the OS)
CACHE_VALUE_BYTES = 2  # the latent table is float16


class HomesTooLarge(AstarNavError):
    """The homes of a run would not fit in this machine's memory."""


def waypoint_bytes_per_home(homes: int) -> int:
    """The waypoint-window LRU bound of each home: one home keeps the cached env's; several share it, each keeping
    at least the tasks' default window cache."""
    return WAYPOINT_BYTES if homes <= 1 else max(WAYPOINT_CACHE_BYTES, WAYPOINT_BYTES // homes)


@dataclass(frozen=True)
class HomeCost:
    """One home's latent cache and goal-field memory (bytes) and its cache's size in poses."""

    scene: str
    poses: int
    cache_bytes: int
    field_bytes: int
    cache_built: bool

    @property
    def total_bytes(self) -> int:
        return self.cache_bytes + self.field_bytes

    def line(self, poses_per_s: float | None) -> str:
        """``home NAME: cache ... , goal fields <= ..., in all ...`` as the run prints it at start."""
        if self.cache_built:
            build = "built"
        elif poses_per_s:
            build = f"~{self.poses / poses_per_s / 60:.1f} min to build"
        else:
            build = "to build"
        return (
            f"home {self.scene}: latent cache {self.poses:,} poses, {mib(self.cache_bytes)} ({build}); "
            f"goal fields <= {mib(self.field_bytes)}; {mib(self.total_bytes)} in all"
        )


def mib(n: float) -> str:
    return f"{n / 2**20:,.0f} MiB" if n < 2**30 else f"{n / 2**30:,.2f} GiB"


def home_cost(
    bundle: SceneBundle, spacing: float, nz: int, train_goals: int, envs: int, homes: int, cache_built: bool
) -> HomeCost:
    """The cost of training ``envs`` agents in ``bundle`` among ``homes`` homes with latent ``nz`` and the lattice
    ``spacing``; ``train_goals``: the home's training episodes (distinct final goals at most)."""
    poses = Lattice(bundle.navmap, LatticeSpec(spacing)).num_poses
    cell_bytes = int(bundle.navmap.free.size) * 4  # one float32 field
    finals = min(FIELD_CAPACITY, int(train_goals)) * cell_bytes
    stack = int(envs) * MAX_WAYPOINTS * cell_bytes
    return HomeCost(
        scene=bundle.name,
        poses=poses,
        cache_bytes=poses * len(PARTS) * int(nz) * CACHE_VALUE_BYTES,
        field_bytes=finals + stack + waypoint_bytes_per_home(homes),
        cache_built=cache_built,
    )


def available_memory() -> int:
    """Bytes this machine has available now (``MemAvailable``), else the physical memory."""
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_fits(costs: list[HomeCost], available: int) -> None:
    """Refuse homes whose caches and goal fields together exceed ``HEADROOM`` of ``available`` bytes."""
    need, room = sum(c.total_bytes for c in costs), int(available * HEADROOM)
    if need > room:
        per_home = need / len(costs)
        fit = max(0, int(room // per_home))
        advice = f"give at most {fit} homes, or" if fit else "not one home fits: give"
        raise HomesTooLarge(
            f"--scenes: {len(costs)} homes need {mib(need)} (~{mib(per_home)} a home: latent cache and goal fields) "
            f"and this machine has {mib(available)} available ({HEADROOM:.0%} usable): {advice} a coarser "
            "--lattice-spacing"
        )
