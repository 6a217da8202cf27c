r"""The follower's sliding-surface synchronization law, Eq. (21)-(28) of [1]_.

The follower, with a known model and measured ``(q, dq)``, synchronizes to the
virtual manipulator through the Slotine-Li reference velocity of Eq. (22):

.. math::
    e = x - x_v,\ \dot e = \dot x - \dot x_v \quad (21),\qquad
    \dot y_v = \dot x_v - \Lambda e \quad (22),

    \ddot y_v' = (L_1^2 - L_2) e_v + L_1 L_2 z - \Lambda \dot e \quad (24),\qquad
    s = \dot x - \dot y_v \quad (26),

    \tau = M(x)\ddot y_v' + C(x, \dot x)\dot y_v + F(x)\dot y_v + g(x)
            - K_d s - K_p e \quad (28).

The part ``L_1 J_m(q_m) \dot q_m`` of the reference acceleration (25) is unknown to
the follower and is left out, exactly as in the paper (``law="paper"``). Two named
options add ``L_1 v`` to the reference acceleration (so ``M(x) L_1 v`` to (28)) for a
feed-forward velocity ``v``: ``"virtual-ff"`` with ``v = \dot x_v`` from (19)
(available to the follower), and ``"oracle-ff"`` with the true ``v = \dot x_m`` (for
diagnosis only). With ``v`` the follower's closed loop becomes
``M \dot s + (C + F + K_d) s + K_p e = -M L_1 (\dot x_m - v)``.

Every function marked *pure, compiled* is one function on arrays that the numpy path
runs as it is and :mod:`armsync.fast` compiles with numba.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
.. [2] J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators",
   Int. J. Robotics Research, 1987.
"""

from __future__ import annotations

import math
from typing import Any

from numba.extending import register_jitable

from armsync.linalg import add, mm, mtv, mv, scale, sub
from armsync.models.base import Array
from armsync.models.opspace import nullspace_torque
from armsync.models.planar2 import Planar2

#: Codes of the follower laws inside compiled code (``FollowerControl.law`` names them).
PAPER, VIRTUAL_FF, ORACLE_FF, ADAPTIVE = 0, 1, 2, 3
LAW_CODES = {"paper": PAPER, "virtual-ff": VIRTUAL_FF, "oracle-ff": ORACLE_FF,
             "adaptive": ADAPTIVE}


@register_jitable
def reference_acceleration(e_v: Array, z: Array, dx_v: Array, dx_m: Array, L1: Array,
                           L2: Array, law: int) -> Array:
    """The follower's reference acceleration before ``- Lambda de`` (pure, compiled).

    ``law = PAPER``: the known part of (23), ``(L1^2 - L2) e_v + L1 L2 z`` of (24).
    ``VIRTUAL_FF`` adds ``L1 dx_v`` and ``ORACLE_FF`` adds ``L1 dx_m`` (the true
    leader velocity, simulation only) in place of the unknown ``L1 J_m dq_m`` of (25).
    """
    a = add(mv(sub(mm(L1, L1), L2), e_v), mv(mm(L1, L2), z))  # (24), the known part of (23)
    if law == VIRTUAL_FF:  # (the adaptive law passes VIRTUAL_FF when its option is on)
        a = add(a, mv(L1, dx_v))  # named option, not the paper's law: L1 dx_v for (25)
    elif law == ORACLE_FF:
        a = add(a, mv(L1, dx_m))  # named option, diagnosis only: the true L1 dx_m of (25)
    return a


@register_jitable
def follower_law(x: Array, dx: Array, M_x: Array, C_x: Array, F_x: Array, g_x: Array,
                 x_ref: Array, v_ref: Array, a_ref: Array, Lam: Array, K_p: Array,
                 K_d: Array, use_F: bool
                 ) -> tuple[Array, Array, Array, Array, Array, Array]:
    """Eq. (21), (22), (24), (26), (28): ``(tau_x, e, de, s, dy_v, ddy_v)`` (pure, compiled).

    ``(x_ref, v_ref, a_ref)`` is the reference: the virtual manipulator's
    ``(x_v, dx_v, reference_acceleration(...))`` in the paper's scheme, or another
    leader-velocity source's estimate (:mod:`armsync.control.estimators`). ``use_F``
    keeps the ``F(x) dy_v`` term of (28) (``friction_model = "model"``).
    """
    e = sub(x, x_ref)  # (21)
    de = sub(dx, v_ref)  # (21)
    dy_v = sub(v_ref, mv(Lam, e))  # (22)
    ddy_v = sub(a_ref, mv(Lam, de))  # (24)
    s = sub(dx, dy_v)  # (26)
    tau_x = sub(sub(add(add(mv(M_x, ddy_v), mv(C_x, dy_v)), g_x), mv(K_d, s)),
                mv(K_p, e))  # (28)
    if use_F:
        tau_x = add(tau_x, mv(F_x, dy_v))  # (28), the F(x) dy_v term
    return tau_x, e, de, s, dy_v, ddy_v


@register_jitable
def posture_torque(q: Array, dq: Array, g: Array, posture: Array, K: float, D: float
                   ) -> Array:
    """``tau_0 = g(q) - K (q - posture) - D dq``: a redundant follower's posture law.

    Pure, compiled; applied through :func:`armsync.models.opspace.nullspace_torque` (issue 15).

    ``g`` completes the gravity compensation: (28) holds ``J^T Jbar^T g`` of it.
    """
    return sub(sub(g, scale(K, sub(q, posture))), scale(D, dq))


@register_jitable
def nullspace_completion(P: Any, tau: Array, J: Array, J_inv: Array, dJ: Array, M_x: Array,
                         C: Array, F: Array, q: Array, dq: Array, g: Array) -> Array:
    """``tau`` of (28) completed for a redundant follower (``J`` wide; pure, compiled).

    ``J_inv`` = ``Jbar``: the task-space dynamics of the arm are ``M_x ddx + C_x dx + F_x dx
    + g_x + [Jbar^T (C + F) - M_x dJ] v_N = J^T``-force, with the null-space velocity
    ``v_N = dq - Jbar J dq``; (28) holds the first four, so that coupling is added (``F``
    only with ``use_F``), which makes the task-space closed loop that of the paper, (29).
    Then the posture of :func:`posture_torque` acts through ``(I - J^T Jbar^T)``
    (:func:`armsync.control.sync.make_posture` applies it to wide ``J`` only).
    """
    v_N = sub(dq, mv(J_inv, mv(J, dq)))
    CF = add(C, F) if P["use_F"] else C
    coupling = sub(mtv(J_inv, mv(CF, v_N)), mv(M_x, mv(dJ, v_N)))
    tau = add(tau, mtv(J, coupling))
    return add(tau, nullspace_torque(J, J_inv, posture_torque(q, dq, g, P["posture"],
                                                              P["ns_K"], P["ns_D"])))


@register_jitable
def clamp_to_reach(x: Array, dx: Array, r_lo: float, r_hi: float) -> tuple[Array, Array]:
    """A planar target clamped to the annulus ``r_lo <= |x| <= r_hi`` (pure, compiled).

    Outside, ``x`` is projected radially onto the boundary and the component of ``dx``
    pointing further out is removed, so the target and the command stay bounded. With
    ``r_lo = 0`` and ``r_hi = inf`` (every arm but a two-link one, or no margin) the
    target is returned unchanged.
    """
    r = math.hypot(x[0], x[1])
    if (r_lo <= r <= r_hi) or r == 0.0:
        return x, dx
    u = scale(1.0 / r, x)
    bound = r_hi if r > r_hi else r_lo
    radial = u[0] * dx[0] + u[1] * dx[1]
    outward = radial > 0.0 if r > r_hi else radial < 0.0
    return scale(bound, u), sub(dx, scale(radial, u)) if outward else dx


def reach_annulus(model: object, margin: float) -> tuple[float, float]:
    """``(r_lo, r_hi)`` of :func:`clamp_to_reach` for ``model``: none unless two-link."""
    if margin <= 0 or not isinstance(model, Planar2):
        return 0.0, math.inf
    return abs(model.a1 - model.a2) + margin, model.a1 + model.a2 - margin
