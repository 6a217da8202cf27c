r"""Leader tracker: operational-space inverse dynamics with the leader's exact model.

The leader knows itself (model and friction); only the follower side is denied the
leader's model, velocity and input. With the exact model the tracking error obeys
``ddx~ + K_d dx~ + K_p x~ = 0`` for ``x~ = x_d - x_m``.

.. math:: \tau_x = M_x(\ddot x_d + K_d(\dot x_d - \dot x_m) + K_p(x_d - x_m))
          + C_x \dot x_m + F_x \dot x_m + g_x,\qquad \tau_m = J_m^T \tau_x

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007,
   Sect. 6.
.. [2] L. Sciavicco and B. Siciliano, *Modelling and Control of Robot Manipulators*,
   McGraw-Hill, 1996, Sect. 6.6 (operational-space inverse dynamics control).
"""

from __future__ import annotations

from numba.extending import register_jitable

from armsync.config.scenario import LeaderGains
from armsync.linalg import add, mv, sub
from armsync.models.base import ArmModel, Array
from armsync.models.opspace import joint_torque, opspace_terms


@register_jitable
def leader_law(x_m: Array, dx_m: Array, M_x: Array, C_x: Array, F_x: Array, g_x: Array,
               x_d: Array, dx_d: Array, ddx_d: Array, K_p: Array, K_d: Array) -> Array:
    """Operational force of the leader's tracker, the model (3) inverted (pure, compiled)."""
    a = add(add(ddx_d, mv(K_d, sub(dx_d, dx_m))), mv(K_p, sub(x_d, x_m)))
    return add(add(add(mv(M_x, a), mv(C_x, dx_m)), mv(F_x, dx_m)), g_x)  # (3) inverted


def leader_torque(
    model: ArmModel, gains: LeaderGains, q_m: Array, dq_m: Array,
    x_d: Array, dx_d: Array, ddx_d: Array,
) -> Array:
    """Joint torques of the leader's tracker for any :class:`ArmModel` (:func:`leader_law`)."""
    op = opspace_terms(model, q_m, dq_m)
    tau_x = leader_law(op.x, op.dx, op.M_x, op.C_x, op.F_x, op.g_x, x_d, dx_d, ddx_d,
                       gains.K_p, gains.K_d)
    return joint_torque(op.J, tau_x)  # tau_q = J^T tau_x
