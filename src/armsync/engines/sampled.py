"""The sampled-data engine with ideal sensors and actuators.

Both controllers are evaluated at the sample instants; torques are held (ZOH); the
virtual manipulator's state is advanced by forward Euler of (10)-(11), as a
discrete-time implementation would; the arms are integrated by RK4 with
``plant_substeps`` steps per sample. The loop is
:func:`~armsync.loop.compose.make_loop`'s ``sampled_loop``: compiled end to end for
two-link arms, the same source in numpy otherwise.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armsync.config.scenario import Scenario
from armsync.control.params import initial_virtual_state
from armsync.engines.params import loop_args
from armsync.engines.progress import Ticker
from armsync.errors import Interrupted
from armsync.fast.family import python_loop
from armsync.loop.state import (
    failure_of,
    initial_state,
    leader_samples,
    recorded,
    recording_events,
    rows_to_signals,
    sample_times,
    split_sizes,
    state_sizes,
)
from armsync.models.base import Array
from armsync.results.result import SIGNALS, Failure, row_width


def run(sc: Scenario, signals: dict[str, Array], tick: Ticker
        ) -> tuple[int, Failure | None, dict[str, Any]]:
    """Run the loop; returns the samples filled, the failure and no hardware data.

    (The loop reports its progress only at its end.)
    """
    st = sc.simulation
    grid = sample_times(sc)
    q_m, dq_m, q_v, z, q, dq = split_sizes(initial_state(sc), *state_sizes(sc))
    a = loop_args(sc)
    S = initial_virtual_state(a.PF, q_v, z)
    rows = np.full((grid.size, len(SIGNALS), row_width(sc)), np.nan)
    theta = np.full((grid.size, a.PF["theta0"].shape[-1]), np.nan)
    rec, _ = leader_samples(sc, grid)
    try:
        if sc.recording is not None and a.compiled:  # the leader's q_m: the recording's
            filled, code, arm = a.module.recorded_loop(a.PL, a.PF, S, a.c_m, a.c, a.c_p, rec, q,
                                                      dq, grid, st.plant_substeps,
                                                      st.singular_threshold,
                                                      st.divergence_bound, rows, theta)
        elif sc.recording is not None:
            filled, code, arm = python_loop(a.backend).recorded_loop(
                a.PL[0], a.PF[0], S[0], a.c_m, a.c, a.c_p, rec, q.copy(), dq.copy(), grid,
                st.plant_substeps, st.singular_threshold, st.divergence_bound, rows, theta)
        elif a.compiled:
            filled, code, arm = a.module.sampled_loop(a.PL, a.PF, S, a.c_m, a.c, a.c_pm, a.c_p,
                                                     q_m, dq_m, q, dq, grid, st.plant_substeps,
                                                     st.singular_threshold,
                                                     st.divergence_bound, rows, theta)
        else:
            filled, code, arm = python_loop(a.backend).sampled_loop(
                a.PL[0], a.PF[0], S[0], a.c_m, a.c, a.c_pm, a.c_p, q_m.copy(), dq_m.copy(),
                q.copy(), dq.copy(), grid, st.plant_substeps, st.singular_threshold,
                st.divergence_bound, rows, theta)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the samples recorded are kept
        rows_to_signals(rows, signals, recorded(rows))
        raise Interrupted(exc, recorded(rows)) from None
    rows_to_signals(rows, signals, filled)
    if sc.follower_control.law == "adaptive":
        signals["theta_hat"] = theta  # the estimate of (A2), per parameter
    events = recording_events(sc)  # the gaps of a recorded leader (no watchdog here)
    if code == 0:
        return filled, None, events
    return filled, failure_of(sc, code, arm, float(grid[filled])), events
