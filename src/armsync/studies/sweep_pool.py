"""A sweep's points on a local process pool: a bounded window of submissions, retries.

Points are handed to the pool a few at a time (four per worker in flight), so a sweep of
millions of points starts at once and holds a window, not every point, in memory. A
worker that dies (killed, or out of memory) breaks the pool: the pool is started again
and the points that were in flight are run once more, up to :data:`RESTARTS` times;
after that the sweep stops (exit 3) with what is done kept, resumable. The workers
are those of :func:`armsync.studies.parallel.new_pool`: they die with the parent.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from itertools import islice
from typing import Any

from armsync.errors import Stopped
from armsync.studies.parallel import new_pool, stop_pool

#: Times the pool is started again after a worker died, per sweep.
RESTARTS = 2
#: Points in flight per worker.
WINDOW = 4


def _submit(pool: ProcessPoolExecutor, running: dict[Future[dict[str, Any]], Any],
            run: Callable[..., dict[str, Any]], batch: Iterable[Any], args: tuple[Any, ...]
            ) -> None:
    for p in batch:
        running[pool.submit(run, args[0], p, *args[1:])] = p


def pool_results(run: Callable[..., dict[str, Any]], points: Iterable[Any], workers: int,
                 *args: Any) -> Iterator[dict[str, Any]]:
    """``run(args[0], point, *args[1:])`` for each point on ``workers`` processes, as done."""
    todo = iter(points)
    retry: list[Any] = []
    restarts = 0
    while True:
        pool = new_pool(workers)
        running: dict[Future[dict[str, Any]], Any] = {}
        try:
            _submit(pool, running, run, retry, args)
            _submit(pool, running, run, islice(todo, max(0, WINDOW * workers - len(retry))),
                    args)
            retry = []
            while running:
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    point = running.pop(fut)
                    try:
                        row = fut.result()
                    except BrokenProcessPool:
                        retry.append(point)
                        continue
                    yield row
                if retry:
                    raise BrokenProcessPool
                _submit(pool, running, run, islice(todo, len(done)), args)
            return
        except BrokenProcessPool:
            retry += list(running.values())
            restarts += 1
            if restarts > RESTARTS:
                raise Stopped("a sweep worker process died (killed, or out of memory) "
                              f"{restarts} times; the points done so far are kept: run the "
                              "same command again to resume") from None
            print(f"armsync: a sweep worker process died (killed, or out of memory); "
                  f"starting the pool again and running its {len(retry)} unfinished points "
                  f"once more ({restarts} of {RESTARTS})", file=sys.stderr)
        finally:
            stop_pool(pool)
