"""Named benchmarks: a scene, a fixed file of held-out test episodes (hash recorded) and one protocol.

Protocol (every benchmark): greedy actions, at most 500 steps per episode, success within 0.2 m of
the goal, every episode of the file played once from its own reset (8 at a time for agent kinds that act on a
batch; results in file order), metrics (success, SPL, SoftSPL) averaged over episodes. The first submission
to a benchmark checks its episode file against the scene and
records (pins) its sha256 in the store; from then on a changed file is refused and a missing one is an error.
Only a submission pins: ``benchmark eval`` checks without recording. A pinned file, and the scene holding a
benchmark's held-out file, are never replaced by a command (``leaderboard.protection``, for built-in and
added benchmarks alike).
"""

from __future__ import annotations

import gzip
import json
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from astarnav_core.errors import AstarNavError
from astarnav_core.paths import scenes_dir
from scene_import.bundle import SceneBundle, sha256_file
from scene_import.errors import SceneError

from .errors import LeaderboardError
from .registry import resolve

PROTOCOL: dict[str, Any] = {
    "actions": "greedy",
    "max_steps": 500,
    "success_distance_m": 0.2,
    "num_envs": 1,  # per episode: each is played from its own reset (8 at once for batched agent kinds)
    "metrics": "per-episode, averaged over episodes",
}


@dataclass(frozen=True)
class BenchmarkDef:
    """A benchmark: where its scene and episodes come from and how its env is built."""

    name: str
    scene: str  # bundle name, e.g. "quantico-0"
    family: str  # scene family (``scene_import.families``) that builds the scene when it is missing
    scene_seed: int
    n_episodes: int = 500
    episode_seed: int = 0
    split: str = "test"
    env_factory: str = "tasks:make_env"
    env_id: str = "PointNav-v1"  # a ManiSkill env id registered as a PointNav task (``tasks.vector.env_class``)
    episode_maker: str = "tasks.episodes:make_episodes"
    episode_saver: str = "tasks.episodes:save_episodes"
    episode_loader: str = "tasks.episodes:load_episodes"  # (path, bundle): checks every episode
    description: str = ""
    episodes_file: str = ""  # a benchmark added on a scene: its own file name beside the split files
    episodes_sha256: str = ""  # fixed when the benchmark was added: any other file is refused
    scene_rebuild: str = ""  # the command that rebuilds the scene (added benchmarks; built-ins: from family)
    transfer_to: str = ""  # the benchmark of the other home a study's TL-SWP rows are tested on (if any)

    def episodes_path(self, root: str | Path | None = None) -> Path:
        """``<scenes>/<scene>/episodes/<split>.json.gz`` (where ``benchmark episodes make`` writes), or the
        added benchmark's own ``episodes_file`` there."""
        return scenes_dir(root) / self.scene / "episodes" / (self.episodes_file or f"{self.split}.json.gz")

    def protocol(self) -> dict[str, Any]:
        return {
            **PROTOCOL,
            "split": self.split,
            "n_episodes": self.n_episodes,
            "episode_seed": self.episode_seed,
        }


_BENCHMARKS: dict[str, BenchmarkDef] = {
    "pointnav-quantico-v1": BenchmarkDef(
        "pointnav-quantico-v1",
        "quantico-0",
        "quantico",
        0,
        description="the paper's protocol: the training home, held-out test episodes",
        transfer_to="pointnav-tl-pleasant-v1",
    ),
    "pointnav-tl-pleasant-v1": BenchmarkDef(
        "pointnav-tl-pleasant-v1",
        "pleasant-0",
        "pleasant",
        0,
        description="transfer: the other home (the paper's TL setting)",
    ),
    "pointnav-quantico-v2": BenchmarkDef(
        "pointnav-quantico-v2",
        "gibson-quantico-0",
        "gibson-quantico",
        0,
        description="a Gibson-scale home matching Gibson's Quantico (85 m2, 6 rooms, furniture, textures)",
        transfer_to="pointnav-tl-pleasant-v2",
    ),
    "pointnav-tl-pleasant-v2": BenchmarkDef(
        "pointnav-tl-pleasant-v2",
        "gibson-pleasant-0",
        "gibson-pleasant",
        0,
        description="transfer to a Gibson-scale home matching Gibson's Pleasant (162 m2, 11 rooms)",
    ),
}
DEFAULT_BENCHMARK = "pointnav-quantico-v1"


def register_benchmark_def(bench: BenchmarkDef) -> None:
    """Add a benchmark definition (extensions and tests)."""
    _BENCHMARKS[bench.name] = bench


def builtin_benchmarks() -> list[BenchmarkDef]:
    """The built-in and registered benchmarks (``leaderboard.protection.all_benchmarks`` adds the data root's)."""
    return list(_BENCHMARKS.values())


def benchmark_names(root: str | Path | None = None) -> list[str]:
    """Built-in and registered benchmarks, and those added on scenes of the data root."""
    from .custom import added_names

    return sorted(set(_BENCHMARKS) | set(added_names(root)))


def get_benchmark(name: str, root: str | Path | None = None) -> BenchmarkDef:
    """A benchmark by name: built-in or registered, else one added on a scene of the data root."""
    if name in _BENCHMARKS:
        return _BENCHMARKS[name]
    from .custom import load_added

    added = load_added(name, root)
    if added is None:
        raise LeaderboardError(f"unknown benchmark {name!r}; known: {', '.join(benchmark_names(root))}")
    return added


@dataclass(frozen=True)
class PreparedBenchmark:
    """A benchmark checked against the store: its definition, episode file and that file's hash."""

    bench: BenchmarkDef
    episodes_path: Path
    episodes_sha256: str
    n_episodes: int
    data_root: Path | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "bench": asdict(self.bench),
            "episodes_path": str(self.episodes_path),
            "episodes_sha256": self.episodes_sha256,
            "n_episodes": self.n_episodes,
            "data_root": None if self.data_root is None else str(self.data_root),
        }


def count_episodes(path: Path) -> int:
    """Number of episodes in a Habitat ``pointnav_v1`` json / json.gz file."""
    try:
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt") as fh:
            data = json.load(fh)
        episodes = data["episodes"]
        if not isinstance(episodes, list):
            raise TypeError("'episodes' is not a list")
        return len(episodes)
    except (OSError, EOFError, zlib.error, ValueError, KeyError, TypeError) as exc:
        raise LeaderboardError(f"{path}: not a pointnav_v1 episode file ({exc})") from exc


def scene_rebuild_command(bench: BenchmarkDef) -> str:
    """The command that rebuilds a benchmark's scene (procedural: its family and seed; imported: re-import)."""
    if bench.scene_rebuild:
        return bench.scene_rebuild
    if bench.family:
        return f"benchmark scenes build --family {bench.family} --seed {bench.scene_seed} --name {bench.scene}"
    return f"benchmark scenes import MESH --name {bench.scene} (the mesh, --up and --scale it was imported with)"


def episodes_command(bench: BenchmarkDef, root: str | Path | None) -> str:
    """The command that writes a benchmark's test episode file again (same scene, count and seed: same bytes)."""
    return (
        f"benchmark episodes make --scene {bench.scene} --split {bench.split} -n {bench.n_episodes} "
        f"--seed {bench.episode_seed} --out {bench.episodes_path(root)}"
    )


def _ensure_scene(bench: BenchmarkDef, root: str | Path | None) -> SceneBundle:
    try:
        return SceneBundle.load(bench.scene, data_root=root)
    except SceneError:
        if (scenes_dir(root) / bench.scene).exists():
            raise
    from scene_import.families import build_family_scene

    return build_family_scene(bench.family, bench.scene_seed, name=bench.scene, data_root=root)


def prepare_benchmark(
    name: str, store: Any, root: str | Path | None = None, create: bool = True, record: bool = True
) -> PreparedBenchmark:
    """Check (and on first use create and, with ``record``, pin) a benchmark's scene and test episode file.

    A file is pinned only after every episode loads on the benchmark's scene; ``record=False`` (``benchmark
    eval``) checks a pinned file's hash and pins nothing.
    """
    bench = get_benchmark(name, root)
    path = bench.episodes_path(root)
    recorded = store.benchmark(bench.name)
    pinned = bench.episodes_sha256 or (recorded or {}).get("episodes_sha256", "")
    folder = scenes_dir(root) / bench.scene
    if not folder.is_dir() and (pinned or not bench.family or not create):
        raise LeaderboardError(
            f"scene {bench.scene!r} of benchmark {bench.name!r} is missing (no folder {folder}): "
            f"rebuild it with `{scene_rebuild_command(bench)}`, then its test episodes with "
            f"`{episodes_command(bench, root)}`"
        )
    bundle = _ensure_scene(bench, root)  # every pinned bundle file is checked here, before anything runs
    if not path.is_file() and pinned:
        by = "fixed at creation" if bench.episodes_sha256 else "recorded by the leaderboard"
        raise LeaderboardError(
            f"{path}: test episodes of benchmark {bench.name!r} are missing ({by} with sha256 {pinned[:12]}...); "
            f"regenerate them with `{episodes_command(bench, root)}`"
        )
    if not path.is_file():
        if not create:
            raise LeaderboardError(f"{path}: test episodes of benchmark {bench.name!r} not found")
        episodes = resolve(bench.episode_maker)(bundle, bench.split, bench.n_episodes, bench.episode_seed)
        resolve(bench.episode_saver)(path, episodes)
    sha = sha256_file(path)
    if bench.episodes_sha256 and sha != bench.episodes_sha256:
        raise LeaderboardError(
            f"{path}: episode file of benchmark {bench.name!r} was changed (sha256 {sha[:12]}..., fixed at "
            f"creation as {bench.episodes_sha256[:12]}...); restore the original file"
        )
    if recorded is not None:
        store.check_episodes_sha(bench.name, path, sha)
    n = count_episodes(path)
    if n < bench.n_episodes:
        raise LeaderboardError(
            f"{path}: {n} episodes, benchmark {bench.name!r} needs {bench.n_episodes}; write them with "
            f"`{episodes_command(bench, root)} --overwrite`"
        )
    if recorded is None:
        try:
            resolve(bench.episode_loader)(path, bundle)
        except AstarNavError as exc:
            raise LeaderboardError(
                f"benchmark {bench.name!r}: its test episode file is not usable, so it is not pinned: {exc}"
            ) from exc
        if record:
            store.register_benchmark(bench.name, bench.scene, str(path), sha, n, bench.protocol())
    return PreparedBenchmark(bench, path, sha, n, None if root is None else Path(root))
