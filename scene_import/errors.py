"""The one error type every package raises for bad user input."""

from __future__ import annotations


class AstarNavError(Exception):
    """A clear, user-facing error: the CLI prints its message and exits non-zero, no traceback."""


class SceneError(AstarNavError):
    """A scene bundle, mesh or scan that cannot be used (the message names the file and why)."""
