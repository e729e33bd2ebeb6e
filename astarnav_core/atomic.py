"""Atomic writes: a crash leaves the old state whole and never a half-written file or folder.

Every folder ``atomic_dir`` makes carries ``OWNER_MARKER``, a small JSON file naming the writer's kind
(``FOLDER_KINDS``). A writer replaces only a folder of its own kind: a site never replaces a scene bundle.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from .diskfull import reported_disk_full
from .errors import OutputRefused

OWNER_MARKER = ".astarnav-output"  # written into every folder atomic_dir makes: "this writer may replace me"
FOLDER_KINDS = {
    "scene": "scene bundle",
    "scan": "scan (COLMAP model and RGB-D frames)",
    "site": "leaderboard site",
    "artifacts": "submission artifacts",
    "report-figures": "figures of a results report (benchmark report)",
    "study": "study",
    "study-archive": "study archive",
    "run": "run",
}
# A marker written before kinds existed holds no kind: the folder's kind is read from the file its writer puts
# there. A folder that shows none of them is of no known kind, and no writer replaces it.
LEGACY_SIGNS = {
    "scene": ("scene.json",),
    "site": ("index.html",),
    "scan": ("sparse",),
    "artifacts": ("training_curve.*", "trajectories.*"),
}


def marker_kind(folder: Path) -> str | None:
    """The kind of writer that made ``folder`` (None: no marker, or an old marker whose kind cannot be told)."""
    marker = Path(folder) / OWNER_MARKER
    if not marker.is_file():
        return None
    try:
        kind = json.loads(marker.read_text()).get("kind")
    except (OSError, ValueError, AttributeError):
        kind = None  # an old plain-text marker
    if kind in FOLDER_KINDS:
        return kind
    return next((k for k, signs in LEGACY_SIGNS.items() if any(any(Path(folder).glob(s)) for s in signs)), None)


def mark_folder(folder: Path, kind: str) -> None:
    """Write ``OWNER_MARKER`` naming ``kind`` into ``folder`` (for writers that make folders themselves)."""
    if kind not in FOLDER_KINDS:
        raise ValueError(f"unknown folder kind {kind!r}; known: {', '.join(FOLDER_KINDS)}")
    marker = {"writer": "astar-nav-bench", "kind": kind, "note": "this writer may replace this folder"}
    (Path(folder) / OWNER_MARKER).write_text(json.dumps(marker) + "\n")


def check_output_dir(final: Path, kind: str, overwrite: bool = False, protected: Sequence[Path] = ()) -> None:
    """Refuse an output folder path that a writer of ``kind`` may not fill or replace (OutputRefused says why).

    Allowed: a new path, an empty folder, or (with ``overwrite``) a folder whose marker names ``kind``.
    Refused: a file or symlink, a non-empty folder made by someone else or by a writer of another kind, and
    any folder in ``protected`` (the data root, a benchmark's pinned file, ...) or holding one of them.
    """
    final = Path(final).expanduser()
    if final.is_symlink() or (final.exists() and not final.is_dir()):
        raise OutputRefused(f"{final} exists and is not a folder: refusing to replace it (pick a new folder)")
    resolved = final.resolve()
    for guarded in protected:
        guarded = Path(guarded).expanduser().resolve()
        if resolved == guarded or resolved in guarded.parents:
            raise OutputRefused(
                f"{final} is or holds {guarded} (data root, database folder or a benchmark's pinned file): "
                "refusing to write into it (pick a new or empty folder)"
            )
    if final.is_dir() and any(final.iterdir()):
        if not (final / OWNER_MARKER).is_file():
            raise OutputRefused(
                f"{final} is a non-empty folder this program did not make (no {OWNER_MARKER} "
                "marker): refusing to replace it (pick a new or empty folder)"
            )
        found = marker_kind(final)
        if found != kind:
            what = f"a {FOLDER_KINDS[found]} folder" if found else "a folder of unknown kind (old marker)"
            raise OutputRefused(
                f"{final} is {what}; a {FOLDER_KINDS[kind]} writer replaces only a {FOLDER_KINDS[kind]} "
                "folder: pick a new or empty folder"
            )
        if not overwrite:
            raise OutputRefused(f"{final} already exists (pass --overwrite to replace it)")


@contextlib.contextmanager
def atomic_dir(final: Path, kind: str, overwrite: bool = False, protected: Sequence[Path] = ()) -> Iterator[Path]:
    """Yield a temporary folder beside ``final``, marked as made by a writer of ``kind``; on success it is
    renamed into place.

    ``final`` must pass ``check_output_dir`` (before the work and again before the swap): the only folder ever
    replaced is an empty one or one a writer of the same kind made.
    """
    final = Path(final)
    if kind not in FOLDER_KINDS:
        raise ValueError(f"unknown folder kind {kind!r}; known: {', '.join(FOLDER_KINDS)}")
    check_output_dir(final, kind, overwrite, protected)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
    try:
        mark_folder(tmp, kind)
        yield tmp
        check_output_dir(final, kind, overwrite, protected)
        if final.exists():
            old = final.with_name(f".{final.name}.old-{os.getpid()}")
            os.replace(final, old)
            os.replace(tmp, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def atomic_file(final: Path, mode: str = "wb") -> Iterator[Any]:
    """Open a temporary file beside ``final`` for writing; renamed into place when closed without error.

    A full disk (``ENOSPC``, also inside torch.save's ``RuntimeError``) raises ``DiskFull`` naming ``final``.
    """
    final = Path(final)
    with reported_disk_full(final):
        final.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.tmp-", dir=final.parent)
        try:
            with os.fdopen(fd, mode) as fh:
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


def write_json(path: Path, obj: Any) -> None:
    """Write JSON atomically, pretty-printed."""
    with atomic_file(path, "w") as fh:
        json.dump(obj, fh, indent=2, sort_keys=False)
        fh.write("\n")
