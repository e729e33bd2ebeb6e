"""What no command may replace: a benchmark's pinned held-out episode file and the scene that holds it.

One registry serves every check: ``all_benchmarks`` lists the built-in and registered benchmarks and those
added on the data root's scenes (``benchmark leaderboard add``), so an added benchmark is protected exactly
like a built-in one. A file is pinned when the store recorded its sha256 (first submission) or, for an added
benchmark, from its creation (the definition holds the hash).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from astarnav_core.paths import scenes_dir
from scene_import.pins import read_meta, rebuild_command

from .benchmarks import BenchmarkDef, builtin_benchmarks
from .custom import added_benchmarks
from .errors import LeaderboardError


@dataclass(frozen=True)
class Pin:
    """A benchmark's pinned episode file and the hash it must keep (several homes: the pin over all their files)."""

    bench: BenchmarkDef
    path: Path
    sha256: str
    by: str  # "the leaderboard" (store) or "its definition" (added benchmark)


def all_benchmarks(root: str | Path | None = None) -> list[BenchmarkDef]:
    """Every benchmark of the data root: built-in and registered, then those added on its scenes."""
    return [*builtin_benchmarks(), *added_benchmarks(root)]


def pinned_files(root: str | Path | None = None) -> list[Pin]:
    """The pinned episode files of every benchmark (store rows are read read-only; no store: definitions only)."""
    from .store import Store, default_db_path

    rows: dict[str, dict[str, Any]] = {}
    benches = all_benchmarks(root)
    if default_db_path(root).is_file():
        with Store(default_db_path(root), readonly=True) as store:
            rows = {b.name: row for b in benches if (row := store.benchmark(b.name)) is not None}
    pins = []
    for bench in benches:
        for _, path in bench.episode_files(root):  # a benchmark of several homes: each home's file, one pin
            if bench.name in rows:
                pins.append(Pin(bench, path.resolve(), rows[bench.name]["episodes_sha256"], "the leaderboard"))
            elif bench.episodes_sha256:
                pins.append(Pin(bench, path.resolve(), bench.episodes_sha256, "its definition"))
    return pins


def check_not_benchmark_file(path: str | Path, root: str | Path | None = None) -> None:
    """Refuse to replace ``path`` when it is a benchmark's pinned held-out episode file.

    A missing pinned file may be written again (its hash is checked when the benchmark is next used).
    """
    target = Path(path).expanduser().resolve()
    if not target.exists():
        return
    for pin in pinned_files(root):
        if target == pin.path:
            raise LeaderboardError(
                f"{target} is the held-out episode file of benchmark {pin.bench.name!r}, pinned by {pin.by} "
                f"(sha256 {pin.sha256[:12]}...): it is never replaced; write to another --out"
            )


def rebuilds_same_scene(scene: str, root: str | Path | None, source: dict[str, Any] | None) -> bool:
    """Whether ``source`` (what a build or import would record) is the one scene ``scene`` was made from."""
    if not source:
        return False
    meta = read_meta(scenes_dir(root) / scene)
    recorded = {**meta.get("source", {}), "up": meta.get("up", "z"), "scale": meta.get("scale", 1.0)}
    return all(recorded.get(k) == v for k, v in source.items())


def check_scene_replaceable(scene: str, root: str | Path | None = None, source: dict[str, Any] | None = None) -> None:
    """Refuse to replace a scene bundle that holds any benchmark's held-out episode file, unless ``source``
    rebuilds the very scene (same family and seed, or same mesh file, up axis and scale): that rebuild keeps
    the folder's episode files (``scene_import.pins.carry_over``)."""
    if rebuilds_same_scene(scene, root, source):
        return
    for bench in all_benchmarks(root):
        held_out = bench.episodes_path(root, scene)
        if scene in bench.homes and held_out.exists():
            again = rebuild_command(scene, read_meta(scenes_dir(root) / scene))
            raise LeaderboardError(
                f"scene {scene!r} holds the held-out episodes of benchmark {bench.name!r} ({held_out}); "
                "replacing it would delete them and orphan that benchmark's results. Build under another "
                f"--name (a rebuild from the same source keeps them: `{again} --overwrite`)"
            )
