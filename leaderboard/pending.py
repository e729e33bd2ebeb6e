"""Finished evaluations that could not be recorded (the database stayed locked): kept, and recorded later.

An evaluation of 500 episodes takes minutes; a database that another process holds past the store's busy
timeout, or that cannot be written at that moment, must not throw it away. ``submit`` then writes the result,
atomically, to ``<data_root>/pending/<benchmark>-<sha>-<n>.json``, and the next ``benchmark submit`` or
``benchmark leaderboard`` on the same database records it (``record_pending``) and deletes the file. A
pending result that can no longer be recorded (its name was taken meanwhile, the benchmark's episodes changed)
is renamed ``*.refused`` with the reason printed, never retried and never silently dropped.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from agents.results import EvalResult
from astarnav_core.atomic import write_json
from astarnav_core.paths import data_root

from .errors import LeaderboardError, StoreError
from .store import Store, default_db_path

PENDING_DIR = "pending"
REFUSED_SUFFIX = ".refused"
FORMAT = "astarnav-pending-result/1"


@dataclass
class FinishedEvaluation:
    """Everything the store needs to record one evaluation: the entry (``result.ok``) or the failure."""

    name: str
    sha256: str
    benchmark: str
    episodes_sha256: str
    manifest: dict[str, Any]
    result: EvalResult
    source: str | None = None
    replaces: list[str] = field(default_factory=list)
    db: str = ""  # the database it belongs to (resolved path)

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, **asdict(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FinishedEvaluation:
        if d.get("format") != FORMAT:
            raise ValueError(f"format {d.get('format')!r}, expected {FORMAT!r}")
        fields = {k: v for k, v in d.items() if k != "format"}
        fields["result"] = EvalResult(**fields["result"])
        return cls(**fields)


def pending_dir(root: str | Path | None = None) -> Path:
    """``<data_root>/pending``: finished evaluations waiting for the database."""
    return data_root(root) / PENDING_DIR


def json_scalar(value: Any) -> Any:
    """JSON for numpy scalars an episode's metrics may hold."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def save_pending(done: FinishedEvaluation, root: str | Path | None = None) -> Path:
    """Write ``done`` atomically under the data root; returns its path."""
    folder = pending_dir(root)
    path = folder / f"{done.benchmark}-{done.sha256[:12]}-{os.getpid()}-{time.time_ns()}.json"
    write_json(path, json.loads(json.dumps(done.to_dict(), default=json_scalar)))
    return path


def _db_of(root: str | Path | None, db: str | Path | None) -> Path:
    return Path(db).expanduser().resolve() if db is not None else default_db_path(root)


def pending_files(root: str | Path | None = None, db: str | Path | None = None) -> list[Path]:
    """Pending results of the database ``db`` (default: the data root's), oldest first."""
    folder, want = pending_dir(root), str(_db_of(root, db))
    if not folder.is_dir():
        return []
    found = []
    for path in sorted(folder.glob("*.json"), key=lambda p: p.stat().st_mtime_ns):
        try:
            if json.loads(path.read_text()).get("db") == want:
                found.append(path)
        except (OSError, ValueError, AttributeError):
            found.append(path)  # unreadable: record_pending reports it
    return found


def record_pending(root: str | Path | None = None, db: str | Path | None = None) -> list[str]:
    """Record every pending result of the database; one message per file (recorded, still pending, refused)."""
    from .submit import record_evaluation

    files = pending_files(root, db)
    if not files or not _db_of(root, db).is_file():
        return []
    messages = []
    for path in files:
        try:
            done = FinishedEvaluation.from_dict(json.loads(path.read_text()))
        except (OSError, ValueError, TypeError, KeyError) as exc:
            messages.append(_refuse(path, f"unreadable pending result ({exc})"))
            continue
        try:
            with Store.open(root, done.db) as store:
                outcome = record_evaluation(store, done)
        except StoreError as exc:
            messages.append(f"still pending: {path} ({exc})")
            continue
        except LeaderboardError as exc:
            messages.append(_refuse(path, str(exc)))
            continue
        path.unlink(missing_ok=True)
        messages.append(f"recorded the pending result {path.name}: {outcome.message}")
    return messages


def _refuse(path: Path, reason: str) -> str:
    kept = path.with_name(path.name + REFUSED_SUFFIX)
    os.replace(path, kept)
    return f"pending result {path} cannot be recorded ({reason}); kept as {kept}"
