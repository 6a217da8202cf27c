"""A sweep's points on a Dask cluster, with the cluster's failures made clear.

A scheduler address that is wrong, unreachable, not Dask, or lost along the way is a
message naming it (exit 2), never a traceback; the points done so far are kept.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from itertools import islice
from typing import Any

from armsync.studies.sweep_spec import SweepError

#: Seconds to wait for a scheduler to answer.
CONNECT_TIMEOUT_S = 5


def dask_results(scheduler: str, run: Callable[..., dict[str, Any]], points: Iterable[Any],
                 *args: Any) -> Iterator[dict[str, Any]]:
    """``run(*args[:1], point, *args[1:])`` for each point on the scheduler, as they finish.

    Four points per worker thread of the cluster are in flight at a time, so a sweep of
    millions of points holds a window of them, not all.
    """
    try:
        from distributed import Client, as_completed
    except ModuleNotFoundError:
        raise SweepError("--scheduler: a Dask cluster needs the optional extra: pip install "
                         "'armsync[dask]'") from None
    if "://" not in scheduler:
        raise SweepError(f"--scheduler: expected an address like tcp://host:8786, got "
                         f"{scheduler!r}")
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except Exception as exc:  # noqa: BLE001 - whatever answers there, it is not our scheduler
        raise SweepError(f"--scheduler: no Dask scheduler answered at {scheduler} within "
                         f"{CONNECT_TIMEOUT_S} s ({type(exc).__name__})") from None
    with client:
        base, rest = args[0], args[1:]
        todo = iter(points)
        try:
            window = 4 * max(1, sum(client.nthreads().values()))
            done = as_completed([client.submit(run, base, p, *rest, pure=False)
                                 for p in islice(todo, window)])
            for fut in done:
                yield fut.result()
                for p in islice(todo, 1):
                    done.add(client.submit(run, base, p, *rest, pure=False))
        except Exception as exc:  # noqa: BLE001 - run() never raises: the cluster failed
            raise SweepError(f"--scheduler: lost the Dask cluster at {scheduler} "
                             f"({type(exc).__name__}: {exc}); the points done so far are "
                             "kept: run the same command again to resume") from None
