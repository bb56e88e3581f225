"""Whole optimisation runs of a study in N worker processes (``--jobs N`` of
``experiments.tilt_sweep`` and ``experiments.synthesise``; the tilt sweep's use:
:func:`pkmjax.paper.sweep.run_in_workers`).

Each worker is a fresh process (``spawn``: JAX is not fork-safe) with its own JAX runtime on
cores / N CPU devices (one on 2 cores with 2 jobs); it builds a problem (the tilt sweep: a
robot's fitness, the first time it gets one of that robot's runs) once and keeps it.  The
parent process stays the only writer of the study's files: it receives each finished run's
(row, record) and stores it exactly as a single-process study does, so resume, shards and
merge behave the same, and a run's numbers do not depend on which process ran it (same
seed, same program).  :func:`run_pool` is the pool.

The tilt sweep's runs are handed out interleaved by robot (I, II, III, IV, I, II, ...): the
workers' first runs are then of different robots, each robot's generation program is
compiled by one worker and the others load it from the persistent compilation cache when
they get to that robot.

Workers die with the parent (Linux ``PR_SET_PDEATHSIG``): a study killed with SIGKILL leaves
no orphaned worker computing a run nobody will store.
"""
from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing as mp
import os
import signal

from pkmjax.backend.compile import cpu_cores, init_jax

__all__ = ["interleave_by_robot", "run_pool", "auto_jobs", "parse_jobs", "WORKER_MEMORY_GB"]

# Peak resident memory of one worker running a paper study's run (100 particles, Ts 0.01 s:
# about 2.5 GB, BENCHMARKS.md "Current figures"), with room for the compiler's peaks.
WORKER_MEMORY_GB = 3.5


def _available_memory_gb(meminfo: str = "/proc/meminfo") -> float | None:
    try:
        with open(meminfo) as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) / 2**20
    except (OSError, ValueError, IndexError):
        pass
    return None


def auto_jobs(n_runs: int, cores: int | None = None, memory_gb: float | None = None,
              meminfo: str = "/proc/meminfo") -> int:
    """``--jobs auto``: one worker per core, at most one per run and as many as the available
    memory holds (``WORKER_MEMORY_GB`` each); 1 on one core.  Whole runs side by side use
    the cores better than one run sharded over them (BENCHMARKS.md, "Parallel study runs":
    a study of 8 paper runs 1.53x faster with 2 jobs on 2 cores, the quick study 1.85x).
    ``cores`` and ``memory_gb`` default to this host's (affinity mask, MemAvailable of
    ``meminfo``; where that cannot be read, the cores alone decide)."""
    cores = cpu_cores() if cores is None else cores
    memory_gb = _available_memory_gb(meminfo) if memory_gb is None else memory_gb
    by_memory = cores if memory_gb is None else int(memory_gb // WORKER_MEMORY_GB)
    return max(1, min(cores, int(n_runs), by_memory))


def parse_jobs(value: str) -> int | str:
    """The ``--jobs`` argument: a whole number >= 1 or ``auto``."""
    if str(value).strip().lower() == "auto":
        return "auto"
    try:
        n = int(value)
    except ValueError:
        raise ValueError(f"--jobs must be a whole number >= 1 or 'auto', got {value!r}") from None
    if n < 1:
        raise ValueError(f"--jobs must be >= 1, got {n}")
    return n


def interleave_by_robot(runs):
    """The runs [(robot, angle, rep), ...] reordered round-robin over the robots (each robot's
    runs keep their order)."""
    by_robot: dict = {}
    for r in runs:
        by_robot.setdefault(r[0], []).append(r)
    queues = list(by_robot.values())
    out = []
    while any(queues):
        for q in queues:
            if q:
                out.append(q.pop(0))
    return out


def _die_with_parent(parent_pid: int):
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: a killed study may leave workers running
        pass
    # a parent killed while this worker was starting (before the line above) left it
    # orphaned already, and the signal will never come
    if os.getppid() != parent_pid:
        os._exit(1)


def _pool_init(cache_dir: str, jobs: int, parent_pid: int, worker_init, init_args):
    _die_with_parent(parent_pid)
    init_jax(cache_dir, jobs=jobs)  # cores / jobs CPU devices (one each on 2 cores, 2 jobs)
    worker_init(*init_args)


def run_pool(items, jobs: int, worker_init, init_args: tuple, worker_run, on_result,
             cache_dir: str | None):
    """Call ``worker_run(*item)`` for every item of ``items`` in ``jobs`` worker processes
    and ``on_result(item, result)`` in this process as each finishes (completion order).

    Each worker runs :func:`pkmjax.backend.compile.init_jax` (cores / jobs CPU devices, the
    persistent compilation cache ``cache_dir``), then ``worker_init(*init_args)`` once;
    ``worker_init`` and ``worker_run`` are module-level functions (they are pickled by
    name).  A failing item raises here after the items already finished were handed to
    ``on_result``; the items not started are cancelled."""
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    items = list(items)
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=min(jobs, len(items)) or 1, mp_context=ctx,
                                initializer=_pool_init,
                                initargs=(cache_dir or "", jobs, os.getpid(), worker_init,
                                          init_args)) as pool:
        futures = {pool.submit(worker_run, *item): item for item in items}
        try:
            for f in cf.as_completed(futures):
                on_result(futures[f], f.result())
        except BaseException:
            for f in futures:
                f.cancel()
            raise
