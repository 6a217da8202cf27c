"""Engines of the closed loop behind one interface, chosen in one place.

Every engine is a module with ``run(scenario, signals, tick) -> (filled, failure,
hardware)``: it fills the preallocated ``signals`` up to ``filled`` samples and says why
it stopped early, if it did. :func:`engine_for` is the only place an engine is chosen.

``continuous``
    :mod:`armsync.engines.continuous`, the whole loop as one ODE (scipy).
``sampled``
    :mod:`armsync.engines.sampled`, the sampled-data loop with ideal sensors, compiled
    end to end for two-link arms.
``realistic``
    :mod:`armsync.engines.realistic`, sensors, link faults, actuators, other velocity
    sources and the ODE or MuJoCo plant; also a recorded leader with missing samples
    (NaN rows) or gaps longer than the watchdog's timeout, which the watchdog handles.
"""

from __future__ import annotations

from types import ModuleType

from armsync.config.scenario import Scenario
from armsync.loop.state import needs_watchdog


def engine_name(sc: Scenario) -> str:
    """Which engine runs ``sc``: ``"continuous"``, ``"sampled"`` or ``"realistic"``."""
    if sc.simulation.mode == "continuous":
        return "continuous"
    return "realistic" if sc.realistic or needs_watchdog(sc) else "sampled"


def engine_for(sc: Scenario) -> ModuleType:
    """The engine module that runs ``sc``."""
    import importlib

    return importlib.import_module(f"armsync.engines.{engine_name(sc)}")
