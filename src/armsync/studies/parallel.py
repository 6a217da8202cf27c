"""Worker processes: an ordered parallel map, and workers that never outlive their parent.

Every pool of armsync (this map, :func:`armsync.studies.sweep_pool.pool_results`) starts its
workers with :func:`start_worker`: Ctrl-C is the parent's to handle, SIGTERM ends a
worker, and a worker dies with its parent, even a parent killed by SIGKILL (no orphan
keeps computing). On Linux the kernel sees to it (``prctl(PR_SET_PDEATHSIG, SIGKILL)``);
elsewhere a thread of the worker checks twice a second whether its parent has changed
(a process whose parent died is adopted by another). A pool is stopped by
:func:`stop_pool`, which kills its workers at once instead of waiting for their runs.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: ``prctl`` option of Linux: the signal a process gets when its parent dies.
PR_SET_PDEATHSIG = 1
#: Seconds between two checks of the parent where the kernel does not watch it.
WATCH_S = 0.5


def _kernel_watches_parent() -> bool:
    """Ask Linux to SIGKILL this process when its parent dies; whether it agreed."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(WATCH_S)
    os._exit(1)  # the parent is gone: nobody reads this worker's results


def die_with_parent(parent: int) -> None:
    """Make this process end when process ``parent`` (its parent) ends, however it ends."""
    watched = _kernel_watches_parent()
    if os.getppid() != parent:  # the parent died before the kernel was asked
        os._exit(1)
    if not watched:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                         name="armsync-parent-watch").start()


def start_worker(parent: int) -> None:
    """Initializer of every worker process of ``parent`` (:data:`os.getpid` of the parent).

    Ctrl-C reaches the whole process group: the parent stops the pool, so a worker
    ignores it; SIGTERM simply ends the worker (not the parent's clean-stop handler,
    which a forked worker inherits); the worker dies with its parent.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(parent)


def new_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool of ``workers`` workers started by :func:`start_worker`."""
    return ProcessPoolExecutor(max_workers=workers, initializer=start_worker,
                               initargs=(os.getpid(),))


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop every worker of ``pool`` now (on Ctrl-C or SIGTERM too: none is left behind).

    SIGKILL: a worker holds nothing to save (the parent writes the outcomes), and a
    forked worker that has not yet reset its handlers (:func:`start_worker`) must not
    run the parent's SIGTERM handler.
    """
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.kill()
    pool.shutdown(wait=True, cancel_futures=True)


def map_ordered(fn: Callable[[T], R], items: Sequence[T], workers: int = 1,
                on_done: Callable[[], None] | None = None) -> list[R]:
    """``[fn(x) for x in items]``, on ``workers`` processes when ``workers > 1``.

    The result order is that of ``items`` whatever the number of workers; ``on_done()``
    is called once per finished item (for a progress bar).
    """
    out: list[R] = []
    if workers <= 1:
        for item in items:
            out.append(fn(item))
            if on_done is not None:
                on_done()
        return out
    pool = new_pool(workers)
    try:
        for result in pool.map(fn, items):
            out.append(result)
            if on_done is not None:
                on_done()
    finally:
        stop_pool(pool)
    return out
