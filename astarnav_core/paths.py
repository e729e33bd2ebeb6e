"""Where scene bundles, runs and the leaderboard live (the data root), checked before anything uses it."""

from __future__ import annotations

import os
import re
from pathlib import Path

from .errors import AstarNavError

ENV_VAR = "ASTARNAV_DATA"
DEFAULT_DATA_ROOT = Path("~/.local/share/astarnav")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_FIX = f"pass --data-root DIR or set ${ENV_VAR} to a folder"


class DataRootError(AstarNavError):
    """A data root that is not a usable folder: a file, under a file, or on a read-only file system."""


def data_root(override: str | os.PathLike | None = None) -> Path:
    """The data root: ``override`` (``--data-root``), else ``$ASTARNAV_DATA``, else ``~/.local/share/astarnav``.

    A path that is (or lies under) something other than a folder is refused; a missing one is fine (writers make it).
    """
    raw = override if override is not None else os.environ.get(ENV_VAR) or DEFAULT_DATA_ROOT
    root = Path(raw).expanduser().resolve()
    for p in (root, *root.parents):
        if p.exists():
            if not p.is_dir():
                where = "is a file" if p == root else f"lies under the file {p}"
                raise DataRootError(f"data root {root} {where}, not a folder: {_FIX}")
            break
    return root


def writable_data_root(override: str | os.PathLike | None = None) -> Path:
    """``data_root(override)``, refused with one line when it could not be written; nothing is created here.

    A missing data root is checked through its nearest existing ancestor (the folder it would be made in), so a
    command refused later for another reason leaves no empty data root behind.
    """
    root = data_root(override)
    existing = next(p for p in (root, *root.parents) if p.exists())
    if not existing.is_dir():
        raise DataRootError(f"cannot create the data root {root}: {existing} is not a folder: {_FIX}")
    if not os.access(existing, os.W_OK):
        what = f"data root {root}" if existing == root else f"data root {root} cannot be made: {existing}"
        raise DataRootError(f"{what} is not writable (a read-only file system or no permission): {_FIX} elsewhere")
    return root


def scenes_dir(root: str | os.PathLike | None = None) -> Path:
    """Folder holding one sub-folder per scene bundle."""
    return data_root(root) / "scenes"


def check_name(name: str, what: str = "scene name") -> str:
    """Reject names that could escape the data root or clash with the file system."""
    if not _NAME_RE.match(name or ""):
        raise AstarNavError(
            f"invalid {what} {name!r}: use 1-64 letters, digits, '_', '-' or '.', starting with a letter or digit"
        )
    return name


def existing_file(path: str | os.PathLike, what: str = "file") -> Path:
    """A user-given path that must be an existing regular file."""
    p = Path(path).expanduser()
    if not p.exists():
        raise AstarNavError(f"{what} not found: {p}")
    if not p.is_file():
        raise AstarNavError(f"{what} is not a regular file: {p}")
    return p.resolve()


def existing_dir(path: str | os.PathLike, what: str = "folder") -> Path:
    """A user-given path that must be an existing folder."""
    p = Path(path).expanduser()
    if not p.exists():
        raise AstarNavError(f"{what} not found: {p}")
    if not p.is_dir():
        raise AstarNavError(f"{what} is not a folder: {p}")
    return p.resolve()
