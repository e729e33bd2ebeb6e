"""``benchmark run --nproc N``: N training processes on this machine through ``torchrun``.

The command re-runs itself under ``python -m torch.distributed.run --standalone --nproc-per-node N -m
benchmark.worker`` (c10d rendezvous on a free local port, no restarts), its command line in ``ASTARNAV_WORKER_ARGV``
(torchrun would read options such as ``--nproc`` as abbreviations of its own); every process then sees torchrun's
``WORLD_SIZE`` and trains its rank (``benchmark.run``). Processes die with the command: torchrun gets SIGTERM when
the command dies (Linux parent-death signal) and stops its workers; each worker gets SIGTERM when torchrun dies.
Several machines: start torchrun on each yourself with ``-m benchmark.cli run ...`` (the README gives the command;
leave ``--nproc`` out there, torchrun's ``WORLD_SIZE`` is the number of processes).

The number of processes is checked before anything runs: at least 1, at most ``os.cpu_count()`` on the CPU
(``--force`` allows more) or the number of GPUs with ``--device cuda``; a job whose ``WORLD_SIZE`` is not
``--nproc``, or that resumes a run trained with another number of processes, is refused.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import subprocess
from typing import Any

from scene_import.errors import AstarNavError

LAUNCHER_PID = "ASTARNAV_TORCHRUN_PID"  # set for the workers: the torchrun process they must die with
WORKER_ARGV = "ASTARNAV_WORKER_ARGV"  # the workers' command line (JSON list), read by benchmark.worker
_PR_SET_PDEATHSIG = 1


def in_job() -> bool:
    """Whether this process is a worker of a torchrun job (torchrun sets ``WORLD_SIZE``)."""
    return "WORLD_SIZE" in os.environ


def saved_nproc(cfg: dict[str, Any]) -> int:
    """How many processes a run config trained with (runs made before ``--nproc``: 1)."""
    return int(cfg.get("nproc") or 1)


def check_nproc(nproc: int, force: bool = False, device: str = "cpu") -> None:
    """At least 1; at most the CPU count (unless ``force``), or the GPU count with a CUDA device."""
    if isinstance(nproc, bool) or not isinstance(nproc, int) or nproc < 1:
        raise AstarNavError(f"--nproc must be a whole number >= 1, got {nproc!r}")
    if device.startswith("cuda"):
        import torch

        gpus = torch.cuda.device_count()
        if nproc > gpus:
            raise AstarNavError(f"--nproc {nproc} with --device cuda needs {nproc} GPUs, this machine has {gpus} "
                                "(one process per GPU)")
        return
    cores = os.cpu_count() or 1
    if nproc > cores and not force:
        raise AstarNavError(f"--nproc {nproc} is more processes than this machine's {cores} CPU cores: they would "
                            f"share cores and train slower; use --nproc {cores} or less, or add --force")


def check_world(nproc: int | None, world_size: int, resumed: int | None = None) -> None:
    """Inside a torchrun job: ``--nproc`` (if given) and a resumed run's saved count must equal ``WORLD_SIZE``."""
    if nproc is not None and nproc != world_size:
        raise AstarNavError(f"--nproc {nproc} disagrees with this torchrun job's WORLD_SIZE {world_size}: --nproc "
                            "is the total number of processes (nodes x processes per node); drop it or fix the "
                            "torchrun command")
    if resumed is not None and resumed != world_size:
        raise AstarNavError(f"the run being resumed trained with {resumed} processes, this job has {world_size} "
                            f"(WORLD_SIZE): continue it with {resumed} (benchmark run --resume NAME --nproc {resumed}"
                            ", or torchrun with that many processes in total); the per-iteration batch and the "
                            "budget's iteration count depend on it")


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Ask Linux to SIGTERM this process when its parent dies (best effort: without glibc it outlives it)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def die_with_launcher() -> None:
    """In a worker that ``launch`` started: SIGTERM when torchrun dies; exit now if it already has."""
    pid = os.environ.get(LAUNCHER_PID)
    if not pid:
        return
    _die_with_parent()
    if str(os.getppid()) != pid:  # torchrun died before the death signal was armed
        os._exit(143)


def torchrun_argv(nproc: int) -> list[str]:
    """The torchrun command that starts ``nproc`` workers (``benchmark.worker``) on this machine."""
    from agents.policy.distributed import torchrun_command

    return torchrun_command(nproc, "benchmark.worker")


def _torchrun_setup(argv: list[str], nproc: int) -> Any:
    """What the torchrun process does before it starts: die with this command, tell its workers its pid (so that
    each can check it is still there when it arms its own death signal) and their command line, and give each one
    OpenMP thread per core it has."""
    def setup() -> None:  # pragma: no cover - runs in the child between fork and exec
        os.environ[LAUNCHER_PID] = str(os.getpid())
        os.environ[WORKER_ARGV] = json.dumps(argv)
        os.environ.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // nproc)))
        _die_with_parent()
    return setup


def launch(argv: list[str], nproc: int, run_name: str | None = None) -> int:
    """Run ``benchmark <argv>`` under torchrun with ``nproc`` processes; 0 on success, else AstarNavError."""
    proc = subprocess.Popen(torchrun_argv(nproc), preexec_fn=_torchrun_setup(argv, nproc))
    try:
        code = proc.wait()
    except KeyboardInterrupt:  # torchrun has the signal too (same process group): let it stop its workers
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=60)
        raise
    if code != 0:
        resume = f"; if it wrote checkpoints, continue it with `benchmark run --resume {run_name}`" if run_name else ""
        raise AstarNavError(f"training with {nproc} processes failed (torchrun exit code {code}): a process "
                            f"stopped and torchrun ended the others; the first failure is reported above "
                            f"(torchrun's 'Root Cause' names its rank){resume}")
    return 0
