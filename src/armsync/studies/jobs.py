"""The runs of a command that keeps them: compiled first, then run, each kept as it ends.

:func:`compile_first` compiles (or loads) the kernels the runs need in this process,
before any worker starts, saying so when numba's cache misses them; :func:`run_rows`
runs the rest here, on local processes (:func:`armsync.studies.sweep_pool.pool_results`, whose
workers die with this process) or on a Dask cluster, and hands each row to
:class:`armsync.studies.finished.FinishedRuns` as it finishes, so that an interrupted command
loses only the runs in flight and the same command resumes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from armsync.config.scenario import Scenario
from armsync.engines import engine_name
from armsync.engines.simulator import simulate
from armsync.fast import compile_notice, compile_seconds, interruptible, kernel_kind
from armsync.fast.backend import resolve_backend
from armsync.loop.state import state_sizes
from armsync.models.planar2 import Planar2
from armsync.studies.finished import FinishedRuns
from armsync.studies.sweep_pool import pool_results

#: One row: ``row(scenario, job)``, a module-level function (the pools pickle it).
Row = Callable[[Scenario, Any], dict[str, Any]]
#: Samples of the short run that compiles a kind of kernel.
COMPILE_SAMPLES = 20


def _indexed(row: Row, item: tuple[int, Any], sc: Scenario) -> dict[str, Any]:
    return {**row(sc, item[1]), "_index": item[0]}


def _results(row: Row, sc: Scenario, todo: list[tuple[int, Any]], workers: int,
             scheduler: str | None) -> Iterator[dict[str, Any]]:
    """``_indexed`` rows of ``todo``, as they finish: here, on local processes or on Dask."""
    if scheduler is not None:
        from armsync.studies.sweep_dask import dask_results

        yield from dask_results(scheduler, _indexed, todo, row, sc)
    elif workers <= 1 or len(todo) <= 1:
        for item in todo:
            yield _indexed(row, item, sc)
    else:
        yield from pool_results(_indexed, todo, min(workers, len(todo)), row, sc)


def run_rows(row: Row, sc: Scenario, jobs: Sequence[Any], *, workers: int = 1,
             scheduler: str | None = None, on_done: Callable[[], None] | None = None,
             kept: FinishedRuns | None = None) -> list[dict[str, Any]]:
    """``[row(sc, job) for job in jobs]``, in order, the runs of ``kept`` not run again.

    On ``workers`` processes or the Dask scheduler at ``scheduler``; each new row is kept
    in ``kept`` as it finishes; ``on_done()`` is called after each (a progress bar).
    """
    rows: dict[int, dict[str, Any]] = dict(kept.done) if kept is not None else {}
    todo = [(i, job) for i, job in enumerate(jobs) if i not in rows]
    for done in _results(row, sc, todo, workers, scheduler):
        i = done.pop("_index")
        rows[i] = done
        if kept is not None:
            kept.add(i, done)
        if on_done is not None:
            on_done()
    return [rows[i] for i in range(len(jobs))]


def compile_first(scenarios: Iterable[Scenario], write: Callable[[str], None]) -> None:
    """Compile (or load) the kernels that runs of ``scenarios`` need, here, before workers.

    One run of :data:`COMPILE_SAMPLES` samples per kind of kernel (backend, engine, plant,
    recorded leader, jitter); ``write(text)`` is told before a compile that numba's cache
    misses (:func:`armsync.fast.compile_notice`, with :func:`armsync.fast.compile_seconds`).
    The runs go in a thread, so that Ctrl-C and SIGTERM stop the command at once even while
    LLVM compiles (:func:`armsync.fast.interruptible`); workers forked afterwards have the
    kernels, and compile nothing.
    """
    kinds: dict[tuple[Any, ...], Scenario] = {}
    for v in scenarios:  # the compiled types differ by arm family and by the arms' sizes
        two_link = isinstance(v.follower, Planar2)
        kinds.setdefault((kernel_kind(resolve_backend(v, v.simulation.backend), two_link),
                          engine_name(v), v.plant.backend, v.recording is not None,
                          v.sensors.jitter_s > 0, state_sizes(v)), v)

    def run() -> None:
        for (backend, engine, *_), v in kinds.items():
            sim = dataclasses.replace(v.simulation,
                                      t_end=COMPILE_SAMPLES / v.simulation.sample_rate_hz)
            with compile_notice(write, compile_seconds(backend, engine)):
                simulate(dataclasses.replace(v, simulation=sim))

    interruptible(run)
