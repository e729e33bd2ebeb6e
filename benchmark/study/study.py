"""``benchmark study``: the paper's comparison of curricula, as a grid of ordinary runs and a report on them."""

from __future__ import annotations

import contextlib
import json
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from benchmark.rundir import run_path

from .archive import restore, run_checkpoint, save_all, save_inputs
from .figures import PATH_AGENTS, plot_curves, plot_paths
from .homes_report import grid_results, homes_points, plot_homes
from .prepare_ahead import PrepareAhead
from .progress import save_progress
from .report import RunResult, best_run, collect, write_reports
from .runner import RunCell, classify, execute_cells, prepare_shared
from .spec import Cell, StudyError, StudySpec, cell_benchmark, save_spec, study_dir


def path_agents(spec: StudySpec, root: Path) -> dict[str, dict[str, Any]]:
    """Test paths and per-episode SPL of the first seed's PointNav, SWP-10 and FWP runs (with ``--homes``: those
    of the most homes), from the leaderboard; their first paths are in the benchmark's first home."""
    from leaderboard import Store

    bench = cell_benchmark(spec, spec.cells()[0], root)
    if bench is None or not (Path(root) / "leaderboard.sqlite").is_file():
        return {}
    most = max(c.homes for c in spec.cells())
    out = {}
    with Store.open(root) as store:
        subs = {s["name"]: s for s in store.submissions(bench)}
        for cell in spec.cells():
            sub = subs.get(spec.run_name(cell))
            if cell.curriculum not in PATH_AGENTS or cell.seed != spec.seeds[0] or cell.homes != most or not sub:
                continue
            trajs = [t for t in store.trajectories(sub["id"]) if t.get("xy")]
            spl = [float(e["spl"]) for e in store.episodes(sub["id"])]
            out[cell.curriculum] = {"trajectories": trajs, "spl": spl}
    return out


def write_all(spec: StudySpec, root: Path) -> dict[str, Path]:
    """Reports and figures from the runs finished so far (called after every run, and at the end)."""
    from leaderboard.benchmarks import get_benchmark
    from scene_import.bundle import SceneBundle

    results = collect(spec, root)
    out = write_reports(spec, root, results)
    folder = study_dir(root, spec.name)
    out["curves"] = plot_curves(results, folder / "curves.png", f"study {spec.name}")
    shown = get_benchmark(spec.benchmark, root).homes[0] if spec.benchmark else spec.scene  # where the paths are
    navmap = SceneBundle.load(shown, root).navmap if results else None
    out["paths"] = plot_paths(navmap, path_agents(spec, root), folder / "paths.png")
    if spec.homes:
        points = homes_points(grid_results(spec, results))
        oracle = benchmark_oracle(spec.benchmark, root) if spec.benchmark else None
        out["homes"] = plot_homes(points, folder / "homes.png", f"study {spec.name}", spec.homes, oracle)
    return out


def benchmark_oracle(bench: str, root: Path) -> float | None:
    """The A* oracle's SPL on ``bench`` from the data root's board (None without a full oracle entry)."""
    from leaderboard import Store
    from leaderboard.headroom import headroom
    from leaderboard.ranking import leaderboard
    from leaderboard.store import default_db_path

    if not default_db_path(root).is_file():
        return None
    with Store.open(root) as store:
        return headroom(leaderboard(store, bench), bench).oracle_spl


def run_study(
    spec: StudySpec,
    root: Path,
    jobs: int = 1,
    progress: bool = True,
    device: str = "cpu",
    archive: Path | None = None,
    reuse: list[Path] | None = None,
) -> dict[str, Any]:
    """Run every unfinished cell (training on ``device``: cpu, or cuda with each run on the least busy GPU), then
    write the study's files; returns paths and counts. ``archive`` (``--archive``): restore what it holds first,
    and keep every finished run and the report in it (``benchmark.study.archive``). ``reuse`` (``--reuse``):
    data roots whose finished runs of a cell's training (tested elsewhere) the cell reuses (``.twins``).

    Every grid cell is checked before anything starts (a run folder of other settings is refused); finished runs
    are reused, started ones resumed. ``--transfer`` cells run after the grid (TL-SWP starts from its best SWP-10
    run). Failed runs are reported together at the end, after the others finished.
    """
    if jobs < 1:
        raise StudyError(f"--jobs {jobs}: must be >= 1")
    if device not in ("cpu", "cuda"):
        raise StudyError(f"unknown --device {device!r}; choose cpu or cuda")
    if device == "cuda":
        from benchmark.run import check_cuda

        gpus = check_cuda()
    else:
        gpus = 0
    if archive is not None:
        for line in restore(archive, spec, root):
            tqdm.write(line)
    grid = [classify(spec, root, c) for c in spec.cells()]
    save_spec(spec, root)
    t0 = time.time()
    all_cells = spec.all_cells()
    keep = (lambda: None) if archive is None else (lambda: save_all(archive, spec, root, all_cells))

    def keep_progress() -> None:  # the unfinished runs' checkpoints, and the VAEs they trained (a TL fine-tune)
        if archive is not None:
            save_inputs(archive, spec, root)
            for line in save_progress(archive, spec, root, all_cells):
                tqdm.write(line)

    def phase(cells: list[RunCell], then: Cell | None = None) -> list[str]:
        return _run_phase(spec, root, cells, jobs, progress, device, gpus, keep, reuse, then, keep_progress)

    failures = phase(grid, then=spec.transfer_cells()[0] if spec.transfer else None)
    ran = [c for c in grid if c.status != "done"]
    if spec.transfer and not failures:
        best, retrained, failures = transfer_sources(spec, root, phase)
        ran += retrained
    if spec.transfer and not failures:
        cells = [
            classify(spec, root, c, init=best[c.init_from].run if c.init_from and best[c.init_from] else None)
            for c in spec.transfer_cells()
        ]
        failures = phase(cells)
        ran += [c for c in cells if c.status != "done"]
    out = write_all(spec, root)
    keep()
    if failures:
        raise StudyError(
            f"{len(failures)} of {len(ran)} runs failed (the others are kept; run the study "
            "again to retry):\n" + "\n".join(failures)
        )
    return {"files": out, "runs": len(grid) + len(spec.transfer_cells()), "ran": len(ran), "seconds": time.time() - t0}


def transfer_sources(
    spec: StudySpec, root: Path, phase: Callable[[list[RunCell]], list[str]]
) -> tuple[dict[str, RunResult | None], list[RunCell], list[str]]:
    """The best finished run of each row a transfer run starts from; the runs ``phase`` trained again on the way,
    and its failures. A best run without its checkpoint (restored from an archive made before ``--transfer``
    kept them) is trained again from scratch, its seed's training repeated, until every best run has one."""
    retrained: list[RunCell] = []
    for _ in range(len(spec.seeds) + 1):  # a run trained again may rank below another seed without a checkpoint
        results = collect(spec, root)
        best = {c.init_from: best_run(results, c.init_from) for c in spec.transfer_cells() if c.init_from}
        lost = [b for b in best.values() if b and not (b.run_dir / run_checkpoint(b.run_dir)).is_file()]
        if not lost:
            break
        for b in lost:
            tqdm.write(f"{b.run}: the best {b.curriculum} run has no checkpoint to fine-tune; training it again")
        again = [RunCell(b.cell, b.run, "restart") for b in lost]
        retrained += again
        failures = phase(again)
        if failures:
            return best, retrained, failures
    return best, retrained, []


def typical_run(root: Path, cells: list[RunCell]) -> str:
    """``"; a finished run took N min (median of K)"`` over the finished cells that trained (a run reusing
    another's training only evaluates), from their metrics.json; empty when none did."""
    minutes = []
    for c in cells:
        path = run_path(root, c.name) / "metrics.json"
        if c.status == "done" and path.is_file():
            with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
                metrics = json.loads(path.read_text())
                if not metrics["train"].get("trained_by"):
                    minutes.append(float(metrics["seconds"]["total"]) / 60)
    if not minutes:
        return ""
    return f"; a finished run took {statistics.median(minutes):.0f} min (median of {len(minutes)})"


def _run_phase(
    spec: StudySpec,
    root: Path,
    cells: list[RunCell],
    jobs: int,
    progress: bool,
    device: str,
    gpus: int,
    keep: Callable[[], None],
    reuse: list[Path] | None = None,
    then: Cell | None = None,
    keep_progress: Callable[[], None] | None = None,
) -> list[str]:
    """Prepare the shared inputs of the unfinished cells' scenes, then run them, calling ``keep`` (the
    archive's update) after each finished run and ``keep_progress`` (the unfinished runs') every few minutes;
    returns failure messages. While a set's last runs leave a core idle, the next set's inputs (``then``'s after
    the last set: the next phase's) are prepared on it."""
    todo = [c for c in cells if c.status != "done"]
    tqdm.write(
        f"study {spec.name}: {len(cells)} runs, {len(cells) - len(todo)} finished, "
        f"{sum(c.status == 'resume' for c in todo)} to resume, {sum(c.status != 'resume' for c in todo)} "
        f"to start ({jobs} at a time){typical_run(root, cells)}"
    )
    if not todo:
        return []

    def done(_cell: RunCell) -> None:
        write_all(spec, root)
        keep()

    failures: list[str] = []
    sets = dict.fromkeys(c.cell.training for c in todo)  # one set of homes at a time, prepared first
    groups = [[c for c in todo if c.cell.training == homes] for homes in sets]
    following = [g[0].cell for g in groups[1:]] + [then]  # what to prepare ahead beside each set's last runs
    ahead = None
    try:
        for group, after in zip(groups, following, strict=True):
            if ahead is not None:
                ahead.wait()
            prepare_shared(spec, root, group[0].cell, jobs, vae_ready=keep)
            ahead = PrepareAhead(spec, root, after) if after is not None and jobs > 1 else None
            failures += execute_cells(
                spec,
                group,
                root,
                jobs,
                on_done=done,
                progress=progress,
                device=device,
                gpus=gpus,
                reuse=reuse,
                on_idle=ahead.start if ahead is not None else None,
                on_tick=keep_progress,
            )
    except BaseException:  # interrupted: the next set is prepared again next time
        if ahead is not None:
            ahead.stop()
        raise
    if ahead is not None:  # the next phase starts with what it made (a failed set ends the study: not waited for)
        ahead.stop() if failures else ahead.wait()
    return failures
