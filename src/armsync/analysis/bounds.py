r"""A derived bound on the virtual manipulator's error, and its exact linear prediction.

In continuous time the paper's loop has two exactly linear parts, whatever the arms:

* the leader's inverse-dynamics tracker with its exact model gives, for
  ``x~ = x_d - x_m``, ``ddx~ + K_d dx~ + K_p x~ = 0``;
* the virtual manipulator's closed loop (11)-(12) of [1]_ is
  ``de_v = -L1 e_v - L2 z - dx_m``, ``dz = e_v``, with ``dx_m = dx_d - dx~``.

So ``xi = (x~, dx~, e_v, z)`` obeys ``dxi = A xi + B dx_d`` and ``e_v`` is known in
closed form from the gains, the path and the initial positions alone (no arm model):
:func:`predict_virtual_error` integrates it, an oracle for the nonlinear simulation.

Since ``dx_m(0) = 0`` (all at rest), the part of ``e_v`` forced by the path is
``-(h * ddx_d)`` with ``h`` the impulse response of ``(s^2 I + s L1 + L2)^-1``; hence,
for every ``t``,

.. math::
    \|e_v(t)\| \le \|C e^{A t} \xi_0\| + \|h\|_1 \sup_\tau \|\ddot x_d(\tau)\|

where the first term is the response to the initial errors (leader tracking transient
included) with the path at rest. :func:`virtual_error_bound` evaluates it over a window.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from armsync.config.scenario import Scenario
from armsync.models.base import Array

#: Horizon over which ``||h||_1`` is integrated, in units of the slowest time constant.
H_HORIZON_TIME_CONSTANTS = 60.0
#: Grid points per second for the sup over a window and the ``||h||_1`` integral.
GRID_PER_S = 1000


class VirtualErrorBound(NamedTuple):
    """The bound of :func:`virtual_error_bound` and its two parts."""

    initial_response: float
    forced: float
    h_l1: float
    total: float


def _system(sc: Scenario) -> tuple[Array, Array, Array]:
    n = sc.leader.n
    Kp, Kd = sc.leader_control.K_p, sc.leader_control.K_d
    L1, L2 = sc.virtual.L1, sc.virtual.L2
    Z, identity = np.zeros((n, n)), np.eye(n)
    A = np.block([[Z, identity, Z, Z],
                  [-Kp, -Kd, Z, Z],
                  [Z, identity, -L1, -L2],
                  [Z, Z, identity, Z]])
    B = np.vstack([Z, Z, -identity, Z])
    xi0 = np.concatenate([np.subtract(sc.path.x_start, sc.initial.x_m), np.zeros(n),
                          np.subtract(sc.initial.x_v, sc.initial.x_m), np.asarray(sc.initial.z)])
    return A, B, xi0


def predict_virtual_error(sc: Scenario, t: Array) -> Array:
    """``e_v(t)`` of the continuous loop from the linear model above, shape ``(len(t), n)``."""
    A, B, xi0 = _system(sc)
    n = sc.leader.n
    out = np.empty((t.size, n))
    edges = [0.0, *[b for b in sc.path.breakpoints if 0.0 < b < t[-1]], float(t[-1])]
    xi = xi0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        phase = sc.path.phase_at(0.5 * (a + b))
        sel = (t >= a) & (t <= b)
        sol = solve_ivp(lambda tt, y, ph=phase: A @ y + B @ sc.path(tt, ph)[1], (a, b), xi,
                        method="DOP853", t_eval=np.union1d(t[sel], [b]), rtol=1e-12,
                        atol=1e-14)
        keep = np.isin(sol.t, t[sel])
        out[np.flatnonzero(sel)] = sol.y[2 * n:3 * n, keep].T
        xi = sol.y[:, -1]
    return out


def impulse_response_l1(sc: Scenario) -> float:
    """``||h||_1 = int_0^inf ||h(t)||_2 dt`` for ``h`` of ``(s^2 I + s L1 + L2)^-1``.

    ``h(k dt)`` is the first block of ``step^k [0; I]`` with ``step = expm(Av dt)``; the
    powers are built by doubling (pass ``m`` appends ``step^(2^m)`` times the ``2^m`` so
    far) and their spectral norms taken in one batched SVD. No eigendecomposition: a
    defective ``Av`` (critical damping, ``L1^2 = 4 L2``) is as exact as any other.
    """
    n = sc.leader.n
    L1, L2 = sc.virtual.L1, sc.virtual.L2
    Av = np.block([[np.zeros((n, n)), np.eye(n)], [-L2, -L1]])
    slowest = 1.0 / float(np.min(-np.real(np.linalg.eigvals(Av))))
    t_max = H_HORIZON_TIME_CONSTANTS * slowest
    dt = min(1.0 / GRID_PER_S, slowest / 100.0)
    count = int(t_max / dt) + 1
    X = np.vstack([np.zeros((n, n)), np.eye(n)])[None]  # impulse enters the second block
    power = expm(Av * dt)  # step^(2^m) at pass m
    while X.shape[0] < count:
        X = np.concatenate([X, power @ X])  # X[k] = step^k [0; I], k < 2^(m+1)
        power = power @ power
    norms = np.linalg.norm(X[:count, :n], 2, axis=(1, 2))  # largest singular values
    return float(np.trapezoid(norms, dx=dt))


def virtual_error_bound(sc: Scenario, t0: float, t1: float) -> VirtualErrorBound:
    """Bound on ``sup ||x_v - x_m||`` over ``[t0, t1]`` in the continuous loop (see above)."""
    A, _, xi0 = _system(sc)
    n = sc.leader.n
    ts = np.linspace(t0, t1, int((t1 - t0) * GRID_PER_S) + 1)
    step = expm(A * (ts[1] - ts[0]))
    xi = expm(A * t0) @ xi0
    sup = 0.0
    for _ in ts:
        sup = max(sup, float(np.linalg.norm(xi[2 * n:3 * n])))
        xi = step @ xi
    h_l1 = impulse_response_l1(sc)
    forced = h_l1 * sc.path.acceleration
    return VirtualErrorBound(sup, forced, h_l1, sup + forced)
