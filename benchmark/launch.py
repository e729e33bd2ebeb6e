"""``benchmark run --nproc N``: N training processes on this machine through torch's elastic launcher.

The command becomes torchrun's agent itself (``torch.distributed.launcher.api.elastic_launch``, what ``torchrun
--standalone --nproc-per-node N --max-restarts 0`` runs: c10d rendezvous on a free local port, no restarts) and
starts N workers ``python -m benchmark.worker``, its command line in ``ASTARNAV_WORKER_ARGV`` (torchrun would read
options such as ``--nproc`` as abbreviations of its own). Every worker sees ``WORLD_SIZE`` and trains its rank
(``benchmark.run``). A worker that fails makes the agent stop the others (SIGTERM, then SIGKILL after 30 s) and the
command fail with one error naming the rank; SIGTERM or Ctrl-C on the command stops them the same way, and each
worker dies with the command if it is killed outright (Linux parent-death signal). Several machines: start
torchrun on each yourself with ``-m benchmark.cli run ...`` (the README gives the command; leave ``--nproc`` out
there, torchrun's ``WORLD_SIZE`` is the number of processes).

The number of processes is checked before anything runs: at least 1, at most ``os.cpu_count()`` on the CPU
(``--force`` allows more) or the number of GPUs with ``--device cuda``; a job whose ``WORLD_SIZE`` is not
``--nproc``, or that resumes a run trained with another number of processes, is refused.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Iterator

from astarnav_core.errors import AstarNavError
from astarnav_core.lifeline import arm_parent_death_signal

LAUNCHER_PID = "ASTARNAV_LAUNCHER_PID"  # set for the workers: the process they must die with
WORKER_ARGV = "ASTARNAV_WORKER_ARGV"  # the workers' command line (JSON list), read by benchmark.worker


def in_job() -> bool:
    """Whether this process is a worker of a torchrun job (torchrun sets ``WORLD_SIZE``)."""
    return "WORLD_SIZE" in os.environ


def check_nproc(nproc: int, force: bool = False, device: str = "cpu") -> None:
    """At least 1; at most the CPU count (unless ``force``), or the GPU count with a CUDA device."""
    if isinstance(nproc, bool) or not isinstance(nproc, int) or nproc < 1:
        raise AstarNavError(f"--nproc must be a whole number >= 1, got {nproc!r}")
    if device.startswith("cuda"):
        import torch

        gpus = torch.cuda.device_count()
        if nproc > gpus:
            raise AstarNavError(
                f"--nproc {nproc} with --device cuda needs {nproc} GPUs, this machine has {gpus} (one process per GPU)"
            )
        return
    cores = os.cpu_count() or 1
    if nproc > cores and not force:
        raise AstarNavError(
            f"--nproc {nproc} is more processes than this machine's {cores} CPU cores: they would "
            f"share cores and train slower; use --nproc {cores} or less, or add --force"
        )


def check_world(nproc: int | None, world_size: int, resumed: int | None = None) -> None:
    """Inside a torchrun job: ``--nproc`` (if given) and a resumed run's saved count must equal ``WORLD_SIZE``."""
    if nproc is not None and nproc != world_size:
        raise AstarNavError(
            f"--nproc {nproc} disagrees with this torchrun job's WORLD_SIZE {world_size}: --nproc "
            "is the total number of processes (nodes x processes per node); drop it or fix the "
            "torchrun command"
        )
    if resumed is not None and resumed != world_size:
        raise AstarNavError(
            f"the run being resumed trained with {resumed} processes, this job has {world_size} "
            f"(WORLD_SIZE): continue it with {resumed} (benchmark run --resume NAME --nproc {resumed}"
            ", or torchrun with that many processes in total); the per-iteration batch and the "
            "budget's iteration count depend on it"
        )


def die_with_launcher() -> None:
    """In a worker that ``launch`` started: SIGTERM when the command dies; exit now if it already has."""
    pid = os.environ.get(LAUNCHER_PID)
    if not pid:
        return
    arm_parent_death_signal()
    if str(os.getppid()) != pid:  # the command died before the death signal was armed
        os._exit(143)


@contextlib.contextmanager
def _worker_environment(argv: list[str], nproc: int) -> Iterator[None]:
    """The variables the workers inherit (this process's pid, their command line, OpenMP threads), then unset."""
    extra = {LAUNCHER_PID: str(os.getpid()), WORKER_ARGV: json.dumps(argv)}
    if "OMP_NUM_THREADS" not in os.environ:  # what torchrun sets: the cores shared out, at least one each
        extra["OMP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // nproc))
    os.environ.update(extra)
    try:
        yield
    finally:
        for key in extra:
            os.environ.pop(key, None)


def launch(argv: list[str], nproc: int, run_name: str | None = None) -> int:
    """Run ``benchmark <argv>`` as ``nproc`` processes (this one their agent); 0 on success, else AstarNavError."""
    import uuid

    from torch.distributed.elastic.multiprocessing.api import SignalException
    from torch.distributed.elastic.multiprocessing.errors import ChildFailedError
    from torch.distributed.launcher.api import LaunchConfig, elastic_launch

    config = LaunchConfig(
        min_nodes=1,
        max_nodes=1,
        nproc_per_node=nproc,
        run_id=str(uuid.uuid4()),
        rdzv_backend="c10d",
        rdzv_endpoint="localhost:0",
        max_restarts=0,
        monitor_interval=0.5,
    )
    resume = f"; if it wrote checkpoints, continue it with `benchmark run --resume {run_name}`" if run_name else ""
    with _worker_environment(argv, nproc):
        try:
            elastic_launch(config, entrypoint=sys.executable)("-m", "benchmark.worker")
        except ChildFailedError as exc:
            rank, failure = exc.get_first_failure()
            how = (
                f"was killed by {failure.signal_name()}"
                if failure.exitcode < 0
                else f"exited with code {failure.exitcode} (its error is printed above)"
            )
            raise AstarNavError(
                f"training with {nproc} processes failed: rank {rank} {how}; the other processes were stopped{resume}"
            ) from None
        except SignalException as exc:
            raise AstarNavError(
                f"stopped by {exc.sigval.name}: the {nproc} training processes were ended{resume}"
            ) from None
    return 0
