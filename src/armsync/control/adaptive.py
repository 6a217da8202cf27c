r"""The adaptive follower (``law = "adaptive"``): Slotine-Li adaptation on the s of (26).

Not the paper's law: a named option for a follower whose model is wrong (the paper's
future work). Law (28) cancels the follower's dynamics with the model it believes; here
the dynamic parameters ``theta`` (lumped for ``Planar2``, ten per link for URDF arms)
are estimated on line. With the reference of (22)-(24) mapped to joint space,

.. math::
    \dot q_r = J^{-1}\dot y_v,\qquad \ddot q_r = J^{-1}(\ddot y_v' - \dot J \dot q_r),
    \qquad s_q = J^{-1} s = \dot q - \dot q_r,

    \tau = Y(q, \dot q, \dot q_r, \ddot q_r)\,\hat\theta + \tau_{known}
           - J^T (K_d s + K_p e) \quad (A1)

    \dot{\hat\theta} = -\Gamma Y^T s_q - \sigma(\hat\theta - \theta_0),
    \quad \hat\theta \in [\theta_{lo}, \theta_{hi}] \quad (A2)

where ``Y theta + tau_known = M q_r'' + C(q, dq) q_r' + F q_r' + g`` (the regressor of
the arm family, :func:`armsync.models.planar2.regressor` or Pinocchio's) and
``theta_0`` is the controller's model. With the true ``theta`` the plant gives
``M \dot s_q + (C + F) s_q = Y \tilde\theta - J^T(K_d s + K_p e) + (unknown)``, and
``V_a = V_e + \tfrac12 \tilde\theta^T \Gamma^{-1} \tilde\theta`` (docs/theory.md) has
``\dot V_a = \dot V_e|_{(30)} - \sigma \tilde\theta^T \Gamma^{-1}(\hat\theta - \theta_0)`` with the
projection only removing terms of the right sign. The update is forward Euler at the
controller samples, then the clamp onto the box (discrete-time projection); inside the
dead zone ``|s| <= delta`` the estimate is frozen.

References
----------
.. [1] J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators",
   Int. J. Robotics Research 6(3), 1987.
.. [2] P. A. Ioannou and J. Sun, *Robust Adaptive Control*, Prentice Hall, 1996
   (sigma-modification, dead zone, projection).
"""

from __future__ import annotations

import math
from typing import Any

from numba.extending import register_jitable

from armsync.linalg import add, mtv, mv, scale, sub
from armsync.models.base import Array
from armsync.models.opspace import joint_torque


@register_jitable
def joint_reference(J_inv: Array, dJ: Array, dy_v: Array, ddy_v: Array) -> tuple[Array, Array]:
    """``(dq_r, ddq_r)``: the reference velocity and acceleration of (22)-(24) in joints."""
    dq_r = mv(J_inv, dy_v)
    return dq_r, mv(J_inv, sub(ddy_v, mv(dJ, dq_r)))


@register_jitable
def adaptive_torque(Y: Array, known: Array, theta: Array, J: Array, K_d: Array, K_p: Array,
                    s: Array, e: Array) -> Array:
    """(A1): ``tau = Y theta + known - J^T (K_d s + K_p e)`` (pure, compiled)."""
    return sub(add(mv(Y, theta), known), joint_torque(J, add(mv(K_d, s), mv(K_p, e))))  # (A1)


@register_jitable
def adaptation_rate(P: Any, theta: Array, Y: Array, s_q: Array, s: Array) -> Array:
    """(A2) without the projection: ``-Gamma Y^T s_q - sigma (theta - theta_0)``."""
    if math.sqrt(sum_squares(s)) <= P["dead_zone"]:
        return scale(0.0, theta)  # dead zone: frozen
    return sub(scale(-1.0, mv(P["Gamma"], mtv(Y, s_q))),
               scale(P["sigma"], sub(theta, P["theta0"])))  # (A2)


@register_jitable
def sum_squares(v: Array) -> float:
    """``|v|^2``."""
    acc = 0.0
    for i in range(len(v)):
        acc += v[i] * v[i]
    return acc


@register_jitable
def advance_estimate(P: Any, S: Any, t: float) -> None:
    """Forward Euler of (A2) to ``t`` from the last sample, clamped onto the box (in place)."""
    if not S["started"]:
        return
    h = t - S["t_last"]
    theta, rate = S["theta"], S["dtheta"]
    lo, hi = P["theta_lo"], P["theta_hi"]
    for i in range(len(theta)):
        theta[i] = min(max(theta[i] + h * rate[i], lo[i]), hi[i])  # (A2), projection


@register_jitable
def adaptive_law(P: Any, Y: Array, known: Array, theta: Array, J: Array, J_inv: Array,
                 s: Array, e: Array) -> tuple[Array, Array]:
    """(A1)-(A2): ``(tau, dtheta)`` from the regressor at the joint reference (pure)."""
    tau = adaptive_torque(Y, known, theta, J, P["K_d"], P["K_p"], s, e)
    return tau, adaptation_rate(P, theta, Y, mv(J_inv, s), s)
