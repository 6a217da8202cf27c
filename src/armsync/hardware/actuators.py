"""Drives as a pure function: torque-rate limit, then saturation, per joint."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba.extending import register_jitable

from armsync.models.base import Array

#: A torque that differs from its command by more than this counts as saturated [N m].
SATURATION_TOL_NM = 1e-12


def actuator_dtype(n: int) -> np.dtype:
    """Fields of one arm's drives: limits (``inf`` = none), last torque, counters."""
    return np.dtype([("limit", "f8", (n,)), ("rate", "f8", (n,)), ("prev", "f8", (n,)),
                     ("has_prev", "b1"), ("updates", "i8"), ("saturated", "i8")])


@register_jitable
def actuate(A: Any, tau_cmd: Array, h: float) -> Array:
    """The torque the plant receives for ``tau_cmd`` held over ``h`` seconds; ``A`` updated.

    The change from the previous torque is limited to ``rate * h``, then the torque to
    ``+-limit``; an update whose torque differs from the command (or is not finite)
    counts as saturated.
    """
    n = len(tau_cmd)
    tau = np.empty(n)
    worst = 0.0
    finite = True
    for i in range(n):
        v = tau_cmd[i]
        if A["has_prev"]:
            step = A["rate"][i] * h
            v = A["prev"][i] + min(max(v - A["prev"][i], -step), step)
        v = min(max(v, -A["limit"][i]), A["limit"][i])
        tau[i] = v
        finite = finite and np.isfinite(v)
        worst = max(worst, abs(v - tau_cmd[i]))
    A["updates"] += 1
    if worst > SATURATION_TOL_NM or not finite:
        A["saturated"] += 1
    A["prev"][:] = tau
    A["has_prev"] = True
    return tau
