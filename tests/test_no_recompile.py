"""No setting's value changes a compiled type: a new value runs the code compiled for the first.

The encoders' ring buffer, whose length follows ``sensors.delay_s``, is an array beside
the encoder record (:func:`armsync.hardware.sensors.sensor_buffer`), not a field of it: a
record's field shapes are part of its numba type, so a buffer in the record compiled the
realistic loop once per delay (55-164 s each on a busy 2-core machine).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import armsync
from armsync.config import Scenario
from armsync.config.hardware import PlantSettings
from armsync.fast import planar2

DELAYS_S = (0.001, 0.004, 0.009, 0.020)


def _short(sc: Scenario, **sensors: float) -> Scenario:
    return dataclasses.replace(
        sc, simulation=dataclasses.replace(sc.simulation, t_end=0.05),
        sensors=dataclasses.replace(sc.sensors, **sensors))


@pytest.mark.parametrize(("plant", "entry"), [
    ("mujoco", planar2.realistic_engine_period),
    ("ode", planar2.realistic_ode_loop),
])
def test_every_sensor_delay_runs_the_loop_compiled_for_the_first(plant: str, entry: object
                                                                 ) -> None:
    sc = armsync.load_scenario("paper-realistic")
    if plant == "ode":
        sc = dataclasses.replace(sc, plant=PlantSettings())
    first = armsync.simulate(_short(sc, delay_s=DELAYS_S[0]))
    assert first.status == "ok"
    compiled = len(entry.signatures)  # type: ignore[attr-defined]
    assert compiled >= 1  # the run went through this compiled entry
    lags = []
    for delay in DELAYS_S[1:]:
        r = armsync.simulate(_short(sc, delay_s=delay))
        assert r.status == "ok"
        lags.append(r)
        assert len(entry.signatures) == compiled, delay  # type: ignore[attr-defined]
    # the delay acts: the follower's measured position lags its true one more and more
    gaps = [float(np.max(np.abs(r["q_meas"] - r["q"]))) for r in lags]
    assert gaps[0] < gaps[1] < gaps[2]
