r"""How far a redundant follower's self-motion goes: its null-space metrics (issue 15).

A follower with more joints than coordinates (``n > m``) can move without moving its
tool: the joint velocity's null-space part ``v_N = (I - Jbar J) dq``, with the
dynamically consistent inverse ``Jbar`` of :func:`armsync.models.opspace.task_inverse`. The
posture law of :func:`armsync.control.follower.posture_torque` is what keeps it bounded;
these metrics show that it does:

- ``speed``: ``|v_N|`` [rad/s], peak and at the end;
- ``posture_deviation``: ``|q - posture|`` [rad], peak and at the end.

They are evaluated every :data:`STRIDE_S` seconds (and at the last sample) with the
follower's model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armsync.models.base import coordinate_count
from armsync.models.opspace import task_inverse
from armsync.results.result import Result

#: Spacing of the evaluated samples [s].
STRIDE_S = 0.01


def nullspace_metrics(result: Result) -> dict[str, Any]:
    """``{"nullspace": {...}}`` of a run with a redundant follower; ``{}`` otherwise."""
    sc = result.scenario
    arm = sc.follower
    if arm.n == coordinate_count(arm) or len(result.t) == 0:
        return {}
    q, dq = result["q"], result["dq"]
    ok = np.flatnonzero(np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(dq), axis=1))
    if ok.size == 0:
        return {}
    step = max(1, round(STRIDE_S * sc.simulation.sample_rate_hz))
    rows = np.unique(np.append(ok[::step], ok[-1]))
    posture = sc.follower_control.nullspace.posture_of(q[0])
    speed = np.empty(rows.size)
    for i, k in enumerate(rows):
        J = arm.jacobian(q[k])
        J_bar = task_inverse(J, arm.mass_matrix(q[k]), 0.0)
        speed[i] = np.linalg.norm(dq[k] - J_bar @ (J @ dq[k]))
    dev = np.linalg.norm(q[rows] - posture, axis=1)
    return {"nullspace": {
        "speed_rad_s": {"peak": float(speed.max()), "at_end": float(speed[-1])},
        "posture_deviation_rad": {"peak": float(dev.max()), "at_end": float(dev[-1])},
    }}
