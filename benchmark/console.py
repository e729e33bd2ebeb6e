"""One rich console for every verb: full-width tables even when the output is a pipe or a log file."""

from __future__ import annotations

import shutil

from rich.console import Console


def console() -> Console:
    """A console at least 140 columns wide (rich falls back to 80 when stdout is not a terminal)."""
    return Console(width=max(140, shutil.get_terminal_size((140, 40)).columns))
