"""Record a finished run on the leaderboard: its manifest, its entry and the baselines beside it."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from tqdm import tqdm

from benchmark.run_config import RunConfig
from benchmark.run_reuse import reuse_note
from curricula import waypoints_at_test
from leaderboard import EvalLimits, LeaderboardError, Manifest, Store, leaderboard, submit, submit_baselines
from leaderboard.benchmarks import builtin_benchmarks, get_benchmark
from leaderboard.protection import all_benchmarks
from leaderboard.submission import load_submission

TRAJECTORIES = 24  # test trajectories kept for the run's plot
TASK_BENCHMARKS = {"pointnav": "pointnav-quantico-v1", "pointnav_tl": "pointnav-tl-pleasant-v1"}


def code_version() -> str:
    try:
        return f"astar-nav-bench {version('astar-nav-bench')}"
    except PackageNotFoundError:
        return "astar-nav-bench (source tree)"


def benchmarks_for(task: str, scene: str, env_id: str = "PointNav-v1", root: str | Path | None = None) -> list[str]:
    """Every leaderboard benchmark a run of ``task`` on ``scene`` with ``env_id`` may count for, the one it counts
    for first: the task's own, then the built-in ones on that scene in registry order (SWP-10 trained from scratch
    on pleasant-0 is tested where TL-SWP is), then those added on that scene of data root ``root`` (``benchmark
    leaderboard add``) by name; ``root`` None: the built-in ones only."""
    names = [TASK_BENCHMARKS[task]] if task in TASK_BENCHMARKS else []
    everything = all_benchmarks(root) if root is not None else builtin_benchmarks()
    found = []
    for bench in [*map(get_benchmark, names), *everything]:
        if bench.scene == scene and bench.env_id == env_id and bench.name not in found:
            found.append(bench.name)
    return found


def benchmark_for(task: str, scene: str, env_id: str = "PointNav-v1", root: str | Path | None = None) -> str | None:
    """The benchmark a run counts for (the first of ``benchmarks_for``); None where there is none."""
    found = benchmarks_for(task, scene, env_id, root)
    return found[0] if found else None


def benchmark_choice_line(task: str, scene: str, env_id: str, root: Path) -> str | None:
    """What a run on ``scene`` counts for, said when it has a choice (None: one benchmark or none)."""
    found = benchmarks_for(task, scene, env_id, root)
    if len(found) < 2:
        return None
    return (
        f"benchmark: this run counts for {found[0]} (scene {scene} also has {', '.join(found[1:])}: the task's own "
        "first, then the built-in ones, then those added, by name)"
    )


def test_episodes_path(task: str, scene: str, root: Path, env_id: str = "PointNav-v1") -> Path | None:
    """The benchmark's held-out episode file (created and recorded on first use), or None."""
    from leaderboard import prepare_benchmark

    name = benchmark_for(task, scene, env_id, root)
    if name is None:
        return None
    line = benchmark_choice_line(task, scene, env_id, root)
    if line:
        tqdm.write(line)
    with Store.open(root) as store:
        return prepare_benchmark(name, store, root).episodes_path


def write_manifest(
    run_dir: Path, cfg: RunConfig, checkpoint: Path, vae: Path, steps: int, wall_s: float, use_mu: bool
) -> Manifest:
    """``<run>/manifest.json``: what the leaderboard needs to evaluate the run's policy."""
    manifest = Manifest(
        agent_kind="policy",
        preset=cfg.preset.name,
        vae=str(vae),
        curriculum=cfg.curriculum,
        training_steps=int(steps),
        wall_time_s=float(wall_s),
        seed=cfg.seed,
        code_version=code_version(),
        sensor_width=cfg.preset.sensor,
        sensor_height=cfg.preset.sensor,
        checkpoint=str(Path(checkpoint).relative_to(run_dir)),
        artifacts={"training_curve": "training_curve.png", "trajectories": "trajectories.png"},
        extra={"use_mu": bool(use_mu), "task": cfg.task, "scene": cfg.scene}
        | ({"scenes": list(cfg.scenes)} if cfg.multi_home else {})
        | reuse_note(cfg),
        eval_waypoints=waypoints_at_test(cfg.curriculum),
        inputs=cfg.inputs,
        trained_on=list(cfg.scenes),
    )
    manifest.save(run_dir / "manifest.json")
    return manifest


def record_run(run_dir: Path, cfg: RunConfig, root: Path, episodes: int) -> dict[str, Any] | None:
    """Submit the run and the random / A* oracle baselines on the same ``episodes`` held-out episodes."""
    bench = cfg.benchmark or benchmark_for(cfg.task, cfg.scene, cfg.env_id, root)
    if bench is None:
        return None
    limits = EvalLimits(max_episodes=episodes, keep_trajectories=TRAJECTORIES)
    outcome = submit(run_dir, submission_name(run_dir, cfg.name, root), bench, root=root, limits=limits, seed=cfg.seed)
    try:  # the run's own entry stands whatever happens to the baselines beside it
        baselines = record_baselines(bench, root, episodes, cfg.preset.sensor)
    except LeaderboardError as exc:
        baselines = [f"baselines not submitted: {exc}"]
    with Store.open(root) as store:
        rows = leaderboard(store, bench)
    out: dict[str, Any] = {"benchmark": bench, "status": outcome.status, "entries": len(rows), "baselines": baselines}
    if outcome.result is not None and outcome.result.ok:  # the one evaluation loop's results, as a run reports them
        out["episodes"], out["trajectories"] = outcome.result.episodes, outcome.result.trajectories
    elif outcome.status == "duplicate":  # a resumed run whose entry was recorded before it stopped: read it back
        out.update(entry_episodes(root, bench, outcome.sha256, episodes))
    return out


def entry_episodes(root: Path, bench: str, sha256: str, episodes: int) -> dict[str, Any]:
    """The per-episode results and trajectories of the board's entry of checkpoint ``sha256`` on ``bench``, as its
    evaluation returned them; ``{}`` when it played another number of episodes than ``episodes`` (of the
    benchmark's) would give, so that it is not reported as this run's test."""
    with Store.open(root) as store:
        entry, info = store.find_submission(sha256, bench), store.benchmark(bench)
        if entry is None or info is None:
            return {}
        rows = store.episodes(entry["id"])
        if len(rows) != min(episodes, int(info["n_episodes"])):
            return {}
        played = [  # the store's idx is the episode's index in the benchmark's file, as the evaluation played them
            {k: v for k, v in row.items() if k not in ("submission_id", "idx")} | {"episode_index": float(row["idx"])}
            for row in rows
        ]
        return {"episodes": played, "trajectories": store.trajectories(entry["id"])}


def submission_name(run_dir: Path, name: str, root: Path) -> str:
    """The run's board name: the run's own, or ``<name>-<steps>`` when an earlier checkpoint of the run holds it
    (a finished run resumed with a larger ``--budget``; both entries stay on the board)."""
    sub = load_submission(run_dir)
    with Store.open(root) as store:
        if not store.name_taken(name, sub.sha256):
            return name
    return f"{name}-{sub.manifest.training_steps}"


def record_baselines(bench: str, root: Path, episodes: int | None, sensor: int) -> list[str]:
    """The random and A* oracle entries beside a run's (evaluated once per benchmark and episode count; ``episodes``
    None: all of the benchmark's)."""
    limits = EvalLimits(max_episodes=episodes, keep_trajectories=TRAJECTORIES)
    return [o.message for o in submit_baselines(bench, root, limits=limits, sensor_size=sensor)]
