"""Named benchmarks: a scene, a fixed file of held-out test episodes (hash recorded) and one protocol.

A benchmark of held-out homes (``held_out_homes``, e.g. ``pointnav-unseen-v1``) has one such file per home,
``FAMILY-SEED`` scenes of its family that no training run may use (``leaderboard.held_out``); its episodes are
played home by home in that order and its pin is one sha256 over the homes' files (``episode_set_sha256``).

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
import hashlib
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
    # several homes (``<family>-<seed>``, ``scene`` the first), held out from training: ``n_episodes`` per home
    held_out_homes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "held_out_homes", tuple(self.held_out_homes))
        if self.held_out_homes and (
            self.held_out_homes[0] != self.scene
            or len(set(self.held_out_homes)) != len(self.held_out_homes)
            or any(_family_seed(self.family, home) is None for home in self.held_out_homes)
        ):
            raise LeaderboardError(
                f"benchmark {self.name!r}: held_out_homes {list(self.held_out_homes)} must be distinct "
                f"{self.family}-SEED names, the first its scene {self.scene!r}"
            )

    @property
    def homes(self) -> tuple[str, ...]:
        """The scenes played, in order: the held-out homes, else the one scene."""
        return self.held_out_homes or (self.scene,)

    def home_seed(self, home: str) -> int:
        """The family seed that builds ``home``."""
        seed = _family_seed(self.family, home) if self.held_out_homes else None
        return self.scene_seed if seed is None else seed

    def episodes_path(self, root: str | Path | None = None, home: str | None = None) -> Path:
        """``<scenes>/<scene>/episodes/<split>.json.gz`` (where ``benchmark episodes make`` writes), or the
        added benchmark's own ``episodes_file`` there; ``home``: that held-out home's file."""
        return scenes_dir(root) / (home or self.scene) / "episodes" / (self.episodes_file or f"{self.split}.json.gz")

    def episode_files(self, root: str | Path | None = None) -> list[tuple[str, Path]]:
        """``(home, episode file)`` of every home, in play order."""
        return [(home, self.episodes_path(root, home)) for home in self.homes]

    def protocol(self) -> dict[str, Any]:
        homes = {"homes": list(self.held_out_homes), "order": "home by home"} if self.held_out_homes else {}
        return {
            **PROTOCOL,
            "split": self.split,
            "n_episodes": self.n_episodes,
            "episode_seed": self.episode_seed,
            **homes,
        }


def _family_seed(family: str, home: str) -> int | None:
    """``SEED`` of a home named ``<family>-<SEED>``, else None."""
    head, _, seed = home.rpartition("-")
    return int(seed) if head == family and seed.isdigit() else None


def episode_set_sha256(files: list[tuple[str, str]]) -> str:
    """The pin of a benchmark's episodes: a one-home benchmark's file sha256 itself; several homes: the sha256 of
    the lines ``<home> <file sha256>\\n``, one per home in play order."""
    if len(files) == 1:
        return files[0][1]
    return hashlib.sha256("".join(f"{home} {sha}\n" for home, sha in files).encode()).hexdigest()


def where_played(record: dict[str, Any]) -> str:
    """A benchmark's homes as its store row names them: ``scene quantico-0``, or ``5 held-out homes
    gibson-quantico-100-104`` (a benchmark of several homes records them comma-separated)."""
    from scene_import.families import scenes_label

    homes = tuple(str(record["scene"]).split(","))
    return f"scene {homes[0]}" if len(homes) == 1 else f"{len(homes)} held-out homes {scenes_label(homes)}"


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
    "pointnav-unseen-v1": BenchmarkDef(
        "pointnav-unseen-v1",
        "gibson-quantico-100",
        "gibson-quantico",
        100,
        n_episodes=100,
        description="5 Gibson-scale homes no training run may use (gibson-quantico seeds 100-104), 100 episodes each",
        held_out_homes=tuple(f"gibson-quantico-{seed}" for seed in range(100, 105)),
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
    """A benchmark checked against the store: its definition, episode files and their pin (``episode_set_sha256``)."""

    bench: BenchmarkDef
    episodes_path: Path
    episodes_sha256: str
    n_episodes: int  # in all homes
    data_root: Path | None
    homes: tuple[tuple[str, Path, int], ...] = ()  # (home, episode file, episodes) in play order; () the one scene

    def home_files(self) -> tuple[tuple[str, Path, int], ...]:
        """``(home, episode file, episodes)`` of every home played, in order."""
        return self.homes or ((self.bench.scene, self.episodes_path, self.n_episodes),)

    def to_dict(self) -> dict[str, Any]:
        return {
            "bench": asdict(self.bench),
            "episodes_path": str(self.episodes_path),
            "episodes_sha256": self.episodes_sha256,
            "n_episodes": self.n_episodes,
            "data_root": None if self.data_root is None else str(self.data_root),
            "homes": [[home, str(path), n] for home, path, n in self.home_files()],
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


def scene_rebuild_command(bench: BenchmarkDef, home: str | None = None) -> str:
    """The command that rebuilds a benchmark's scene (``home``: that held-out home; procedural: its family and seed;
    imported: re-import)."""
    home = home or bench.scene
    if bench.scene_rebuild:
        return bench.scene_rebuild
    if bench.family:
        return f"benchmark scenes build --family {bench.family} --seed {bench.home_seed(home)} --name {home}"
    return f"benchmark scenes import MESH --name {home} (the mesh, --up and --scale it was imported with)"


def episodes_command(bench: BenchmarkDef, root: str | Path | None, home: str | None = None) -> str:
    """The command that writes a benchmark's test episode file (``home``'s) again (same scene, count and seed: same
    bytes)."""
    home = home or bench.scene
    return (
        f"benchmark episodes make --scene {home} --split {bench.split} -n {bench.n_episodes} "
        f"--seed {bench.episode_seed} --out {bench.episodes_path(root, home)}"
    )


def _ensure_scene(bench: BenchmarkDef, home: str, root: str | Path | None) -> SceneBundle:
    try:
        return SceneBundle.load(home, data_root=root)
    except SceneError:
        if (scenes_dir(root) / home).exists():
            raise
    from scene_import.families import build_family_scene

    return build_family_scene(bench.family, bench.home_seed(home), name=home, data_root=root)


def _prepare_home(
    bench: BenchmarkDef, home: str, root: str | Path | None, pinned: str, create: bool
) -> tuple[Path, SceneBundle]:
    """One home's scene (built when a family may build it) and test episode file (written on first use)."""
    path = bench.episodes_path(root, home)
    folder = scenes_dir(root) / home
    if not folder.is_dir() and (pinned or not bench.family or not create):
        raise LeaderboardError(
            f"scene {home!r} of benchmark {bench.name!r} is missing (no folder {folder}): "
            f"rebuild it with `{scene_rebuild_command(bench, home)}`, then its test episodes with "
            f"`{episodes_command(bench, root, home)}`"
        )
    bundle = _ensure_scene(bench, home, root)  # every pinned bundle file is checked here, before anything runs
    if not path.is_file() and pinned:
        by = "fixed at creation" if bench.episodes_sha256 else "recorded by the leaderboard"
        raise LeaderboardError(
            f"{path}: test episodes of benchmark {bench.name!r} are missing ({by} with sha256 {pinned[:12]}...); "
            f"regenerate them with `{episodes_command(bench, root, home)}`"
        )
    if not path.is_file():
        if not create:
            raise LeaderboardError(f"{path}: test episodes of benchmark {bench.name!r} not found")
        episodes = resolve(bench.episode_maker)(bundle, bench.split, bench.n_episodes, bench.episode_seed)
        resolve(bench.episode_saver)(path, episodes)
    return path, bundle


def _count_home(bench: BenchmarkDef, home: str, path: Path, root: str | Path | None) -> int:
    """The episodes in a home's file, refused when fewer than the benchmark plays."""
    n = count_episodes(path)
    if n < bench.n_episodes:
        raise LeaderboardError(
            f"{path}: {n} episodes, benchmark {bench.name!r} needs {bench.n_episodes}; write them with "
            f"`{episodes_command(bench, root, home)} --overwrite`"
        )
    return n


def _changed_file(bench: BenchmarkDef, recorded: dict[str, Any], shas: list[tuple[str, str]], root: Any) -> Path:
    """The file to name when a benchmark's pin differs: the home whose file's sha256 differs from the one recorded
    at pinning (a several-home benchmark's protocol keeps them), else the first home's."""
    kept = json.loads(recorded.get("protocol") or "{}").get("episode_files", {})
    changed = [home for home, sha in shas if kept.get(home, sha) != sha]
    return bench.episodes_path(root, (changed or [bench.scene])[0])


def prepare_benchmark(
    name: str, store: Any, root: str | Path | None = None, create: bool = True, record: bool = True
) -> PreparedBenchmark:
    """Check (and on first use create and, with ``record``, pin) a benchmark's scenes and test episode files.

    The files are pinned only after every episode loads on its home's scene; ``record=False`` (``benchmark
    eval``) checks a pinned file's hash and pins nothing. Several homes: one pin over all files
    (``episode_set_sha256``); a changed home's file is named.
    """
    bench = get_benchmark(name, root)
    recorded = store.benchmark(bench.name)
    pinned = bench.episodes_sha256 or (recorded or {}).get("episodes_sha256", "")
    prepared = [_prepare_home(bench, home, root, pinned, create) for home in bench.homes]
    shas = [(home, sha256_file(path)) for home, (path, _) in zip(bench.homes, prepared, strict=True)]
    sha = episode_set_sha256(shas)
    path = prepared[0][0]
    if bench.episodes_sha256 and sha != bench.episodes_sha256:
        raise LeaderboardError(
            f"{path}: episode file of benchmark {bench.name!r} was changed (sha256 {sha[:12]}..., fixed at "
            f"creation as {bench.episodes_sha256[:12]}...); restore the original file"
        )
    if recorded is not None:
        store.check_episodes_sha(bench.name, _changed_file(bench, recorded, shas, root), sha)
    counts = tuple(_count_home(bench, home, p, root) for home, (p, _) in zip(bench.homes, prepared, strict=True))
    if recorded is None:
        for (p, bundle), home in zip(prepared, bench.homes, strict=True):
            try:
                resolve(bench.episode_loader)(p, bundle)
            except AstarNavError as exc:
                raise LeaderboardError(
                    f"benchmark {bench.name!r}: the test episode file of {home} is not usable, so it is not "
                    f"pinned: {exc}"
                ) from exc
        if record:
            protocol = bench.protocol() | ({"episode_files": dict(shas)} if bench.held_out_homes else {})
            where = ",".join(str(p) for p, _ in prepared)
            store.register_benchmark(bench.name, ",".join(bench.homes), where, sha, sum(counts), protocol)
    homes = tuple(zip(bench.homes, (p for p, _ in prepared), counts, strict=True))
    return PreparedBenchmark(bench, path, sha, sum(counts), None if root is None else Path(root), homes)
