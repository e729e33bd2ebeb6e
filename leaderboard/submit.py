"""Submit: validate, evaluate on a benchmark in a child process, record the result or the failure."""

from __future__ import annotations

import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from astarnav_core.atomic import atomic_dir
from astarnav_core.paths import check_name, data_root
from astarnav_core.seeds import check_seed

from .benchmarks import DEFAULT_BENCHMARK, PreparedBenchmark, prepare_benchmark
from .errors import LeaderboardError, StoreError
from .evaluate import EvalLimits, EvalResult, evaluate
from .journal import EvalJournal
from .pending import FinishedEvaluation, save_pending
from .privileged import BASELINES, baseline_manifest, baseline_name, check_privileged
from .store import Store
from .submission import Submission, load_submission

ARTIFACTS = ("training_curve", "trajectories")
RECORD_BUSY_S = 30.0  # how long recording a finished evaluation waits for a locked database before it is kept pending

__all__ = ["BASELINES", "SubmitOutcome", "record_evaluation", "submit", "submit_baselines"]


@dataclass
class SubmitOutcome:
    """``status``: ``ranked`` (new entry), ``duplicate`` (checkpoint already on the board), ``failed`` or
    ``pending`` (evaluated, but the database was locked: the result waits in ``pending_file``)."""

    status: str
    name: str
    benchmark: str
    sha256: str
    submission_id: int | None = None
    failure_id: int | None = None
    result: EvalResult | None = None
    replaced: int = 0  # entries of an older version of this baseline that the new entry replaced
    pending_file: Path | None = None
    pending_reason: str = ""

    @property
    def message(self) -> str:
        if self.status == "ranked":
            n = self.replaced
            older = f"; replaces {n} {'entry' if n == 1 else 'entries'} of its older version" if n else ""
            return f"{self.name}: ranked on {self.benchmark} (entry {self.submission_id}{older})"
        if self.status == "duplicate":
            return (
                f"{self.name}: checkpoint {self.sha256[:12]}... is already on {self.benchmark} "
                f"(entry {self.submission_id}); not counted twice"
            )
        if self.status == "pending":
            return (
                f"{self.name}: evaluated on {self.benchmark}, not recorded yet: {self.pending_reason}; the result is "
                f"kept in {self.pending_file} and the next `benchmark submit` or `benchmark leaderboard` records it"
            )
        r = self.result
        last = r.detail.strip().splitlines()[-1] if r.detail.strip() else ""
        return f"{self.name}: evaluation failed ({r.reason}): {last}"


def artifacts_dir(store: Store | Path, sha256: str, benchmark: str) -> Path:
    """Where a submission's copied artifacts (training curve, trajectories PNG) live beside the database
    (``store``: the store or its path)."""
    path = store.path if isinstance(store, Store) else Path(store)
    return path.parent / "leaderboard_artifacts" / f"{benchmark}-{sha256[:16]}"


def _copy_artifacts(sub: Submission, dest: Path) -> None:
    found = {k: sub.artifact(k) for k in ARTIFACTS}
    if not any(found.values()):
        return
    with atomic_dir(dest, "artifacts", overwrite=True) as tmp:
        for key, src in found.items():
            if src is not None:
                shutil.copyfile(src, tmp / f"{key}{src.suffix.lower()}")


def record_evaluation(store: Store, done: FinishedEvaluation) -> SubmitOutcome:
    """Record a finished evaluation: its entry (replacing ``done.replaces``) or its failure row."""
    r = done.result
    if not r.ok:
        fid = store.add_failure(done.name, done.sha256, done.benchmark, r.reason, r.detail, done.manifest)
        return SubmitOutcome("failed", done.name, done.benchmark, done.sha256, failure_id=fid, result=r)
    stale = set(done.replaces)
    entries = store.submissions(done.benchmark) if stale else []
    replaced = sum(e["checkpoint_sha256"] in stale and e["name"] == done.name for e in entries)
    sid, created = store.add_submission(
        done.name,
        done.sha256,
        done.benchmark,
        done.episodes_sha256,
        done.manifest,
        r.episodes,
        r.seconds,
        r.trajectories,
        source=done.source,
        replaces=tuple(done.replaces),
    )
    status = "ranked" if created else "duplicate"
    return SubmitOutcome(status, done.name, done.benchmark, done.sha256, sid, result=r, replaced=replaced)


def submit(
    target: str | Path,
    name: str,
    benchmark: str = DEFAULT_BENCHMARK,
    root: str | Path | None = None,
    db: str | Path | None = None,
    manifest: str | Path | None = None,
    limits: EvalLimits | None = None,
    seed: int = 0,
    videos: int = 0,
    supersede_baseline: bool = False,
) -> SubmitOutcome:
    """Evaluate ``target`` (run folder, checkpoint or manifest) on ``benchmark`` and record it.

    User errors (bad file, unknown benchmark, tampered episodes, name taken, a privileged kind under a user's
    name, a bad seed, locked database) raise a LeaderboardError before anything is written; agent faults return
    ``status='failed'`` with a failure row. A database locked at the end keeps the result pending
    (``status='pending'``, ``leaderboard.pending``). ``videos``: MP4s of that many of its test episodes are kept
    beside the database for the site. ``supersede_baseline``: ``name`` may belong to earlier versions of the same
    built-in baseline; the new entry replaces theirs on ``benchmark`` in the same transaction.
    """
    check_name(name, "submission name")
    check_seed(seed, "evaluation seed")
    sub = load_submission(target, manifest)
    with Store.open(root, db) as store:
        prepared = prepare_benchmark(benchmark, store, root)
        existing = store.find_submission(sub.sha256, benchmark)
        if existing is not None:
            return SubmitOutcome("duplicate", existing["name"], benchmark, sub.sha256, existing["id"])
        check_privileged(sub.manifest, name, str(target))
        stale = store.older_baselines(name, sub.manifest.agent_kind, sub.sha256) if supersede_baseline else ()
        store.check_name(name, sub.sha256, allow=stale)
        db_path = store.path
    limits = limits or EvalLimits()
    journal = EvalJournal.for_evaluation(root, evaluation_key(sub.sha256, benchmark, prepared, limits, seed))
    try:
        result = evaluate(sub, prepared, limits, seed, journal)  # resumes an evaluation killed part way
    except LeaderboardError:  # refused (the operator's or the submission's mistake): nothing to resume
        journal.discard()
        raise
    if result.ok:
        _copy_artifacts(sub, artifacts_dir(db_path, sub.sha256, benchmark))
        if videos > 0:
            _write_videos(prepared, result, artifacts_dir(db_path, sub.sha256, benchmark) / "videos", videos)
    done = FinishedEvaluation(
        name,
        sub.sha256,
        benchmark,
        prepared.episodes_sha256,
        sub.manifest.to_dict(),
        result,
        source=str(Path(target).expanduser().resolve()),
        replaces=list(stale),
        db=str(db_path),
    )
    try:
        with Store(db_path, busy_timeout_s=RECORD_BUSY_S) as store:
            outcome = record_evaluation(store, done)
    except StoreError as exc:  # locked past the wait, or not writable now: keep the finished evaluation
        kept = save_pending(done, root)
        outcome = SubmitOutcome(
            "pending", name, benchmark, sub.sha256, result=result, pending_file=kept, pending_reason=str(exc)
        )
    journal.discard()  # recorded or kept pending: nothing left to resume
    return outcome


def evaluation_key(
    sha256: str, benchmark: str, prepared: PreparedBenchmark, limits: EvalLimits, seed: int
) -> dict[str, Any]:
    """What makes two evaluations the same one (a journal of another key is not resumed): the submission, the
    benchmark and its episodes, the seed and the limits."""
    return {
        "sha256": sha256,
        "benchmark": benchmark,
        "episodes_sha256": prepared.episodes_sha256,
        "seed": seed,
        "limits": {k: v for k, v in asdict(limits).items() if k != "progress"},
    }


def _write_videos(prepared: PreparedBenchmark, result: EvalResult, dest: Path, n: int) -> None:
    from scene_import.bundle import SceneBundle

    from .video import write_episode_videos

    bundle = SceneBundle.load(prepared.bench.scene, prepared.data_root)
    write_episode_videos(bundle, result.trajectories[:n], dest)


def submit_baselines(
    benchmark: str = DEFAULT_BENCHMARK,
    root: str | Path | None = None,
    db: str | Path | None = None,
    limits: EvalLimits | None = None,
    seed: int = 0,
    sensor_size: int = 64,
    videos: int = 0,
) -> list[SubmitOutcome]:
    """Submit the random and A* oracle baselines (manifests in ``<data_root>/baselines``) to a benchmark.

    Both are blind (the sensor size is not part of their identity) and the oracle ignores its seed, so a
    resubmission at another size or seed is recognised as the same entry. Their version
    (``agents.baselines.BASELINE_VERSIONS``) is, so a baseline whose behaviour changed is played again and
    replaces its older entry. Played on fewer episodes than the benchmark's file (``limits.max_episodes``),
    each is an entry of its own named for the count (``random-50ep``), ranked apart from full-set entries.
    """
    with Store.open(root, db) as store:
        full = prepare_benchmark(benchmark, store, root).n_episodes
    n = full if limits is None or limits.max_episodes is None else min(full, limits.max_episodes)
    episodes = None if n == full else n
    out = []
    for kind in BASELINES:
        folder = data_root(root) / "baselines" / f"{kind}{'' if episodes is None else f'-{n}ep'}"
        folder.mkdir(parents=True, exist_ok=True)
        baseline_manifest(kind, seed, sensor_size, episodes).save(folder / "manifest.json")
        out.append(
            submit(
                folder,
                baseline_name(kind, episodes),
                benchmark,
                root,
                db,
                limits=limits,
                seed=seed,
                videos=videos,
                supersede_baseline=True,
            )
        )
    return out
