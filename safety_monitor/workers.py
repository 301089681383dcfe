"""Worker processes for parallel simulation: single-threaded, deaf to Ctrl-C, dying with their parent.

Three things a plain ``ProcessPoolExecutor`` gets wrong for long simulation jobs:

- A terminal's Ctrl-C goes to the whole foreground process group. OSQP listens for SIGINT during
  a solve and returns "interrupted", which the loop counts as a solver failure: the episode goes
  on and comes out different from the same seed's uninterrupted run. Each worker here starts its
  own session, so only the main process sees the terminal's signal; the solver never does.
- On Ctrl-C (or an error) leaving the ``with`` block would wait for every running task; here the
  workers are killed at once. Their shards are written to a temporary name and renamed when
  complete, so a killed worker leaves nothing a resume would keep.
- Killed with SIGKILL, the main process leaves its workers running (seen: 55 minutes of shards
  written into a re-created folder). Each worker asks the kernel for SIGKILL when its parent dies
  (Linux ``prctl(PR_SET_PDEATHSIG)``) and, elsewhere, polls its parent once a second.

Every worker's BLAS is single-threaded (:data:`SINGLE_THREAD_ENV`): a multi-threaded BLAS sums in
an order that depends on the thread count, and the same seed must give bit-identical
trajectories on any executor with any number of workers.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor

SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
_PR_SET_PDEATHSIG = 1


@contextlib.contextmanager
def single_thread_env() -> Iterator[None]:
    """SINGLE_THREAD_ENV set for the processes spawned inside (numpy reads it when it loads),
    the caller's environment restored after."""
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _watch_parent(parent_pid: int) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(1.0)


def _detach(parent_pid: int) -> None:
    """Worker initializer: a session of its own, SIGINT ignored, death with the parent."""
    if hasattr(os, "setsid"):
        with contextlib.suppress(OSError):
            os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    armed = False
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="watch-parent").start()


def kill_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's processes now and drop its queued tasks (nothing waits for them)."""
    # The executor keeps its processes in ``_processes``; there is no public way to kill them.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    main = threading.current_thread() is threading.main_thread()
    if main:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut this short
    for process in processes:
        with contextlib.suppress(Exception):
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=2.0)
    if main:  # None: a handler not set from Python; Python's own then, not SIG_IGN left behind
        signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)


@contextlib.contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """``workers`` spawned worker processes (see the module doc). Leaving the block normally
    waits for them; leaving it on an exception, Ctrl-C or a closed generator kills them."""
    # The environment holds for the whole block: the executor spawns its processes on submit.
    with single_thread_env():
        context = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=_detach, initargs=(os.getpid(),)
        )
        try:
            yield pool
        except BaseException:
            kill_workers(pool)
            raise
        pool.shutdown(wait=True)
