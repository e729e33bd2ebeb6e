"""The one error type every package raises for bad user input."""

from __future__ import annotations


class AstarNavError(Exception):
    """A clear, user-facing error: the CLI prints its message and exits non-zero, no traceback."""


class SceneError(AstarNavError):
    """A scene bundle, mesh or scan that cannot be used (the message names the file and why)."""


class OutputRefused(AstarNavError):
    """An output path a writer may not fill or replace: a file, the data root, or a folder it did not make."""
