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
options add ``M(x) L_1 v`` to (28) for a feed-forward velocity ``v``:
``"virtual-ff"`` with ``v = \dot x_v`` from (19) (available to the follower), and
``"oracle-ff"`` with the true ``v = \dot x_m`` (for diagnosis only). With ``v`` the
follower's closed loop becomes
``M \dot s + (C + F + K_d) s + K_p e = -M L_1 (\dot x_m - v)``.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
.. [2] J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators",
   Int. J. Robotics Research, 1987.
"""

from __future__ import annotations

from typing import NamedTuple

from armsync.config import FollowerGains, VirtualGains
from armsync.models.base import ArmModel, Array
from armsync.opspace import joint_torque, opspace_terms


class FollowerOutput(NamedTuple):
    """Command and diagnostics of the follower law at one instant."""

    tau: Array
    x: Array
    dx: Array
    e: Array
    de: Array
    s: Array


def follower_torque(
    model: ArmModel, gains: FollowerGains, virtual_gains: VirtualGains,
    q: Array, dq: Array, x_v: Array, dx_v: Array, e_v: Array, z: Array,
    v_ff: Array | None = None, dls_threshold: float = 0.0,
) -> FollowerOutput:
    """Joint torques of the follower law (28) of [1]_ from the virtual manipulator's outputs.

    ``v_ff`` is the feed-forward velocity of the ``"virtual-ff"``/``"oracle-ff"`` laws
    (``dx_v`` or the true ``dx_m``); it must be ``None`` for the paper's law.
    """
    op = opspace_terms(model, q, dq, dls_threshold)
    L1, L2, Lam = virtual_gains.L1, virtual_gains.L2, gains.Lambda
    e = op.x - x_v  # (21)
    de = op.dx - dx_v  # (21)
    dy_v = dx_v - Lam @ e  # (22)
    ddy_v_known = (L1 @ L1 - L2) @ e_v + L1 @ L2 @ z - Lam @ de  # (24)
    s = op.dx - dy_v  # (26)
    tau_x = (op.M_x @ ddy_v_known + op.C_x @ dy_v + op.g_x
             - gains.K_d @ s - gains.K_p @ e)  # (28)
    if gains.friction_model == "model":
        tau_x = tau_x + op.F_x @ dy_v  # (28), the F(x) dy_v term
    if v_ff is not None:
        # named option, not the paper's law: M L1 v in place of the unknown part of (25)
        tau_x = tau_x + op.M_x @ (L1 @ v_ff)
    return FollowerOutput(joint_torque(op.J, tau_x), op.x, op.dx, e, de, s)


def reference_follower_torque(
    model: ArmModel, gains: FollowerGains, q: Array, dq: Array, x_ref: Array, v_ref: Array,
    a_ref: Array, dls_threshold: float = 0.0,
) -> FollowerOutput:
    """The law (21)-(28) with a generic reference ``(x_ref, v_ref, a_ref)``.

    With the virtual manipulator's ``(x_v, dx_v, (L1^2 - L2) e_v + L1 L2 z)`` this is
    :func:`follower_torque` exactly; other leader-velocity sources
    (:mod:`armsync.control.estimators`) supply their own estimates.
    """
    op = opspace_terms(model, q, dq, dls_threshold)
    Lam = gains.Lambda
    e = op.x - x_ref  # (21)
    de = op.dx - v_ref  # (21)
    dy = v_ref - Lam @ e  # (22)
    ddy = a_ref - Lam @ de  # (23)/(24) with the source's acceleration estimate
    s = op.dx - dy  # (26)
    tau_x = op.M_x @ ddy + op.C_x @ dy + op.g_x - gains.K_d @ s - gains.K_p @ e  # (28)
    if gains.friction_model == "model":
        tau_x = tau_x + op.F_x @ dy
    return FollowerOutput(joint_torque(op.J, tau_x), op.x, op.dx, e, de, s)
