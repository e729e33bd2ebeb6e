"""A child process that dies with its parent, even when the parent is killed outright (``kill -9``)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCH_INTERVAL_S = 1.0
EXIT_CODE = 128 + signal.SIGTERM  # what dying of the parent-death signal would report


def arm_parent_death_signal() -> bool:
    """Ask Linux to send this process SIGTERM when its parent dies; False where prctl is not available. Also a
    ``subprocess.Popen`` ``preexec_fn``: the child is armed between fork and exec."""
    if not sys.platform.startswith("linux"):
        return False
    with contextlib.suppress(OSError, AttributeError):
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM) == 0
    return False


def _watch_parent(parent_pid: int, interval_s: float) -> None:
    while True:
        if os.getppid() != parent_pid:  # re-parented: the parent is gone
            os._exit(EXIT_CODE)
        time.sleep(interval_s)


def die_with_parent(parent_pid: int, interval_s: float = WATCH_INTERVAL_S) -> None:
    """Call first thing in a child: it ends when process ``parent_pid`` (its parent) ends.

    Linux's parent-death signal does it at once; a daemon thread that polls the parent pid is the fallback
    elsewhere (and covers a parent that died before the signal was armed: then the child exits now).
    """
    arm_parent_death_signal()
    if os.getppid() != parent_pid:
        os._exit(EXIT_CODE)
    threading.Thread(target=_watch_parent, args=(parent_pid, interval_s), daemon=True, name="parent-watch").start()
