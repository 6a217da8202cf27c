r"""The Rodriguez-Angeles & Nijmeijer leader observer: model-based, joint space.

Source ``rodriguez-nijmeijer`` of ``follower_control.velocity_source``. The follower
estimates the leader's joint velocity from the leader's measured joint positions ``q_m``
with a copy of the leader's dynamics plus a position-error correction (the
Paden / Nicosia-Tomei type of observer the synchronization controllers of [1]_, [2]_,
[3]_ use):

.. math::

    \dot{\hat q} &= \hat p + L_{p1} \tilde q, \qquad \tilde q = q_m - \hat q \\
    \dot{\hat p} &= M(q_m)^{-1}\bigl(\hat\tau_m - C(q_m, \dot{\hat q})\dot{\hat q}
                    - F \dot{\hat q} - g(q_m)\bigr) + L_{p2} \tilde q

with the velocity estimate ``dq_hat = p_hat + L_p1 q_tilde``. Forward Euler per controller
sample, like the other sources (:mod:`armsync.control.estimators`). The follower law gets
``x_ref = f_m(q_m)``, ``v_ref = J_m dq_hat``, ``a_ref = J_m dp_hat + dJ_m dq_hat``.

GUESS (the papers' text was not found; docs/assumptions.md): the exact form above, the
gain rule :func:`rn_gains` (both poles of the linear error dynamics at ``-B``), and what
the follower knows of the leader:

- its dynamics ``M, C, F, g`` are the scenario's leader model (the virtual manipulator of
  the paper needs only the kinematics; this observer needs the whole model);
- its torque ``tau_m`` is unknown; ``leader_torque`` names what stands in for it:
  ``"gravity-friction"`` (``g(q_m) + F dq_hat``: a leader whose own controller cancels its
  gravity and viscous friction, so the observer's model is the free rigid body
  ``M dp_hat = -C dq_hat``; the default), ``"gravity"`` (``g(q_m)``), ``"zero"``, or
  ``"commanded"`` (the leader's own command, outside the scheme's premise: a bound).

References
----------
.. [1] A. Rodriguez-Angeles and H. Nijmeijer, "Mutual synchronization of robots via
   estimated state feedback: a cooperative approach", IEEE Trans. Control Systems
   Technology 12(4), 542-554, 2004.
.. [2] A. Rodriguez-Angeles and H. Nijmeijer, "Synchronizing tracking control for flexible
   joint robots via estimated state feedback", ASME J. Dyn. Syst. Meas. Control 126(1),
   162-172, 2004.
.. [3] A. Rodriguez-Angeles, "Synchronization of mechanical systems", PhD thesis,
   Eindhoven University of Technology, 2002.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba.extending import register_jitable

from armsync.control.estimators import SOURCE_CODES, estimator_dtype
from armsync.errors import InputError
from armsync.linalg import mv, solve
from armsync.models.base import Array, arm_dynamics
from armsync.records import new_records

NAME = "rodriguez-nijmeijer"
RODRIGUEZ_NIJMEIJER = SOURCE_CODES[NAME]
#: What stands in for the leader's unknown torque (codes in the record's ``leader_torque``).
LEADER_TORQUES = ("gravity-friction", "gravity", "zero", "commanded")
GRAVITY_FRICTION, GRAVITY, ZERO, COMMANDED = range(4)
DEFAULT_LEADER_TORQUE = "gravity-friction"


@register_jitable
def rn_gains(B: float) -> tuple[float, float]:
    """``(L_p1, L_p2)`` (times the identity) at bandwidth ``B`` [rad/s] (GUESS).

    ``L_p1 = 2 B``, ``L_p2 = B^2``: the linear part of the error dynamics,
    ``q_tilde'' + L_p1 q_tilde' + L_p2 q_tilde = d``, is critically damped with both poles
    at ``-B``. ``B`` is :func:`armsync.control.estimators.bandwidth_of` (1 rad/s in the
    paper), the rule of every source.
    """
    return 2.0 * B, B * B  # (RN2)


def new_rn_observer(omega: float, q0: Array, leader_torque: str = DEFAULT_LEADER_TORQUE
                    ) -> np.ndarray:
    """A fresh observer record (:func:`~armsync.control.estimators.estimator_dtype`).

    ``x_hat`` holds ``q_hat`` (at ``q0``), ``v`` holds ``p_hat`` (at rest), ``x_prev`` the
    last valid measurement.
    """
    if leader_torque not in LEADER_TORQUES:
        raise InputError(f"leader_torque: expected one of {', '.join(LEADER_TORQUES)}, "
                         f"got {leader_torque!r}")
    q0 = np.asarray(q0, dtype=float)
    E = new_records(estimator_dtype(q0.size))
    E["kind"], E["omega"], E["t_prev"] = RODRIGUEZ_NIJMEIJER, float(omega), math.nan
    E["x_prev"], E["x_hat"] = q0, q0
    E["leader_torque"] = LEADER_TORQUES.index(leader_torque)
    return E


def make_rn_reference(dynamics: Callable[..., Any]) -> Callable[..., Any]:
    """The observer's sample for arms whose terms come from ``dynamics`` (see ``make_loop``).

    Returns ``rn_reference(E, t, c_m, q_meas, fresh, tau_cmd) -> (x_ref, v_ref, a_ref,
    dq_hat)``: ``q_meas`` is read when ``fresh`` (else the last valid one is held),
    ``tau_cmd`` only by the ``"commanded"`` option; ``E`` is advanced (pure law).
    """

    @register_jitable
    def rn_reference(E: Any, t: float, c_m: Any, q_meas: Array, fresh: bool, tau_cmd: Array
                     ) -> tuple[Array, Array, Array, Array]:
        n = len(q_meas)
        h = 0.0 if np.isnan(E["t_prev"]) else t - E["t_prev"]
        E["t_prev"] = t
        L_p1, L_p2 = rn_gains(E["omega"])
        if h > 0:  # forward Euler from the previous sample, with its derivative
            for i in range(n):
                dq_i = E["v"][i] + L_p1 * (E["x_prev"][i] - E["x_hat"][i])  # (RN1)
                E["x_hat"][i] += h * dq_i
                E["v"][i] += h * E["a"][i]
        if fresh:
            for i in range(n):
                E["x_prev"][i] = q_meas[i]
        q = E["x_prev"].copy()
        dq_hat = np.empty(n)
        for i in range(n):
            dq_hat[i] = E["v"][i] + L_p1 * (q[i] - E["x_hat"][i])  # (RN1)
        x, J, dJ, M, C, F, g = dynamics(c_m, q, dq_hat)
        Cv, Fv = mv(C, dq_hat), mv(F, dq_hat)
        rest = np.empty(n)
        for i in range(n):
            if E["leader_torque"] == GRAVITY_FRICTION:
                tau_i = g[i] + Fv[i]
            elif E["leader_torque"] == GRAVITY:
                tau_i = g[i]
            elif E["leader_torque"] == COMMANDED:
                tau_i = tau_cmd[i]
            else:
                tau_i = 0.0
            rest[i] = tau_i - Cv[i] - Fv[i] - g[i]
        acc = solve(M, rest)
        for i in range(n):
            E["a"][i] = acc[i] + L_p2 * (q[i] - E["x_hat"][i])  # (RN1): dp_hat
        dp_hat = E["a"].copy()
        Jv, Ja, dJv = mv(J, dq_hat), mv(J, dp_hat), mv(dJ, dq_hat)
        x_ref, v_ref, a_ref = np.empty(n), np.empty(n), np.empty(n)
        for i in range(n):
            x_ref[i], v_ref[i], a_ref[i] = x[i], Jv[i], Ja[i] + dJv[i]
        return x_ref, v_ref, a_ref, dq_hat

    return rn_reference


#: The observer's sample on model objects (the numpy path).
numpy_rn_reference = make_rn_reference(arm_dynamics)


class RNObserver:
    """The observer fed with measured leader joint positions, from Python.

    A thin holder of the record of :func:`new_rn_observer` around the numpy path's
    :func:`make_rn_reference`; ``model`` is the leader's :class:`~armsync.models.base.ArmModel`.
    """

    def __init__(self, model: Any, omega: float, q0: Array,
                 leader_torque: str = DEFAULT_LEADER_TORQUE) -> None:
        self.model = model
        self.state = new_rn_observer(omega, q0, leader_torque)

    def update(self, t: float, q_meas: Array, tau_cmd: Array | None = None
               ) -> tuple[Array, Array, Array, Array]:
        """``(x_ref, v_ref, a_ref, dq_hat)`` after the sample ``q_meas`` at ``t``."""
        q_meas = np.asarray(q_meas, dtype=float)
        tau = np.zeros_like(q_meas) if tau_cmd is None else np.asarray(tau_cmd, dtype=float)
        return numpy_rn_reference(self.state[0], t, self.model, q_meas,
                                  bool(np.all(np.isfinite(q_meas))), tau)
