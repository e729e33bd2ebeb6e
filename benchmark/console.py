"""One rich console for every verb: full-width tables even when the output is a pipe or a log file."""

from __future__ import annotations

import shutil

from rich.console import Console


def console() -> Console:
    """A console at least 180 columns wide (rich falls back to 80 when stdout is not a terminal; the leaderboard
    table has 12 columns)."""
    return Console(width=max(180, shutil.get_terminal_size((180, 40)).columns))
