"""The plant step: classical RK4 of Eq. (1) with the joint torque held (zero-order hold).

:func:`make_rk4` turns a forward-dynamics function into the one RK4 step that every
engine uses: the compiled sampled loop, the ODE plant of the hardware loop and the numpy
path (where the same source runs uncompiled).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba.extending import register_jitable

from armsync.linalg import add, scale
from armsync.models.base import Array


def make_rk4(accel: Callable[..., Array]) -> Callable[..., tuple[Array, Array]]:
    """``rk4(c, q, dq, tau, h, substeps) -> (q, dq)`` for ``ddq = accel(c, q, dq, tau)``.

    ``substeps`` classical RK4 steps of ``h / substeps`` with ``tau`` held.
    """

    @register_jitable
    def rk4(c: Any, q: Array, dq: Array, tau: Array, h: float, substeps: int
            ) -> tuple[Array, Array]:
        dt = h / substeps
        for _ in range(substeps):
            a1 = accel(c, q, dq, tau)
            v2 = add(dq, scale(0.5 * dt, a1))
            a2 = accel(c, add(q, scale(0.5 * dt, dq)), v2, tau)
            v3 = add(dq, scale(0.5 * dt, a2))
            a3 = accel(c, add(q, scale(0.5 * dt, v2)), v3, tau)
            v4 = add(dq, scale(dt, a3))
            a4 = accel(c, add(q, scale(dt, v3)), v4, tau)
            q = add(q, scale(dt / 6.0, add(add(add(dq, scale(2.0, v2)), scale(2.0, v3)), v4)))
            dq = add(dq, scale(dt / 6.0, add(add(add(a1, scale(2.0, a2)), scale(2.0, a3)),
                                             a4)))
        return q, dq

    return rk4
