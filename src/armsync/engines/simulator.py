"""Closed-loop simulation of leader, virtual manipulator and follower.

:func:`simulate` runs a scenario on the engine :func:`armsync.engines.engine_for`
chooses (continuous ODE, compiled sampled-data loop, or the realistic loop with sensors,
actuators and a physics-engine plant) and returns the sampled :class:`Result`. A run
that reaches a singular configuration or diverges stops, keeps its data up to there
and says which arm, when and why.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import time

import numpy as np

from armsync.config.scenario import Scenario
from armsync.engines import engine_for
from armsync.engines.progress import Progress, Ticker
from armsync.errors import Interrupted
from armsync.loop.state import sample_times, status_of
from armsync.results.result import Result, empty_signals
from armsync.results.versions import installed_versions

__all__ = ["Progress", "simulate"]


def simulate(sc: Scenario, progress: Progress | None = None) -> Result:
    """Run ``sc`` in its configured mode and return the sampled result.

    ``progress(t)``, if given, is called with the simulated time reached, about 200 times
    a run (the compiled sampled loop reports only its end).

    On Ctrl-C (or the command line's SIGTERM) it raises :class:`armsync.errors.Interrupted`,
    whose ``result`` is the run up to the last sample recorded (status ``"interrupted"``;
    the continuous engine keeps the path segments it finished, a compiled loop notices the
    interrupt only at its end).
    """
    n_samples = sc.simulation.n_samples
    signals = empty_signals(n_samples, sc)
    start = time.perf_counter()
    tick = Ticker(progress, sc.simulation.t_end)
    try:
        with np.errstate(all="ignore"):
            filled, failure, hardware = engine_for(sc).run(sc, signals, tick)
    except Interrupted as stop:  # Ctrl-C or SIGTERM: the run up to there comes along
        stop.result = Result(sc, sample_times(sc), signals, "interrupted", None,
                             time.perf_counter() - start, installed_versions(), {}
                             ).truncated(stop.filled)
        raise
    if progress is not None:
        progress(float(sample_times(sc)[max(filled - 1, 0)]))
    wall = time.perf_counter() - start
    result = Result(sc, sample_times(sc), signals, status_of(failure), failure, wall,
                    installed_versions(), hardware)
    return result.truncated(filled) if filled < n_samples else result
