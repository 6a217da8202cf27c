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

from armsync.config import LeaderGains
from armsync.models.base import ArmModel, Array
from armsync.opspace import joint_torque, opspace_terms


def leader_torque(
    model: ArmModel, gains: LeaderGains, q_m: Array, dq_m: Array,
    x_d: Array, dx_d: Array, ddx_d: Array,
) -> Array:
    """Joint torques of the leader's operational-space inverse-dynamics tracker."""
    op = opspace_terms(model, q_m, dq_m)
    a = ddx_d + gains.K_d @ (dx_d - op.dx) + gains.K_p @ (x_d - op.x)
    tau_x = op.M_x @ a + op.C_x @ op.dx + op.F_x @ op.dx + op.g_x  # (3) inverted
    return joint_torque(op.J, tau_x)  # tau_q = J^T tau_x
