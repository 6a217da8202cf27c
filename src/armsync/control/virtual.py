r"""The virtual manipulator: a kinematic copy of the leader that estimates its velocity.

Implements Eq. (8), (10), (11) and (19) of [1]_. The virtual manipulator sees only
``x_m = d_m(q_m)`` computed from the measured leader joint positions and the leader's
kinematics; its state ``(q_v, z)`` lives in the simulator's state vector.

.. math::
    e_v = d_m(q_v) - d_m(q_m) \quad (8), \qquad
    \dot q_v = -J_m^{-1}(q_v)(L_1 e_v + L_2 z) \quad (10), \qquad
    \dot z = e_v \quad (11),

    \dot x_v = J_m(q_v)\dot q_v = -L_1 e_v - L_2 z \quad (19).

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from armsync.config import VirtualGains
from armsync.models.base import ArmModel, Array
from armsync.opspace import dls_inverse


class VirtualOutput(NamedTuple):
    """Outputs and state derivative of the virtual manipulator at one instant."""

    dq_v: Array
    dz: Array
    x_v: Array
    dx_v: Array
    e_v: Array


def virtual_manipulator(
    kinematics: ArmModel, gains: VirtualGains, q_v: Array, z: Array, x_m: Array,
    dls_threshold: float = 0.0,
) -> VirtualOutput:
    """Evaluate Eq. (8), (10), (11), (19) of [1]_ for the measured leader position ``x_m``.

    Only the kinematics of ``kinematics`` (the leader's) are used. ``dls_threshold > 0``
    inverts ``J_m(q_v)`` by damped least squares near its singularities.
    """
    x_v = kinematics.fk(q_v)
    e_v = x_v - x_m  # (8)
    dx_v = -gains.L1 @ e_v - gains.L2 @ z  # (19)
    J = kinematics.jacobian(q_v)
    dq_v: Array
    if dls_threshold > 0:
        dq_v = dls_inverse(J, dls_threshold) @ dx_v  # (10), damped near singularities
    else:
        dq_v = np.linalg.solve(J, dx_v)  # (10)
    dz = e_v  # (11)
    return VirtualOutput(dq_v, dz, x_v, dx_v, e_v)
