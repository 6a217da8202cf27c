r"""The virtual manipulator: a kinematic copy of the leader that estimates its velocity.

Implements Eq. (8), (10), (11) and (19) of [1]_. The virtual manipulator sees only
``x_m = d_m(q_m)`` computed from the measured leader joint positions and the leader's
kinematics; its state ``(q_v, z)`` is passed in and returned, never kept here.

.. math::
    e_v = d_m(q_v) - d_m(q_m) \quad (8), \qquad
    \dot q_v = -J_m^{-1}(q_v)(L_1 e_v + L_2 z) \quad (10), \qquad
    \dot z = e_v \quad (11),

    \dot x_v = J_m(q_v)\dot q_v = -L_1 e_v - L_2 z \quad (19).

A leader with more joints than coordinates (``J_m`` is ``m x n_m``, issue 15) solves (10)
with the damped pseudo-inverse ``J_m^T (J_m J_m^T + lambda^2 I)^-1`` (``virtual.pinv_damping``),
the least-norm joint rate that gives (19) up to the damping. Its ``n_m - m`` extra joints
are then free: left alone, ``q_v`` wanders in the leader's null space, away from the
configurations the leader is in and into singular ones. :func:`virtual_posture` (not in
the paper, whose arms have ``n = m``) pulls it towards the measured ``q_m`` in that null
space only, ``(I - J^+ J) k_0 (q_m - q_v)`` (``virtual.nullspace_gain``), which leaves
``dx_v`` of (19) unchanged.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

from typing import NamedTuple

from numba.extending import register_jitable

from armsync.config.scenario import VirtualGains
from armsync.linalg import add, fresh, mv, neg, scale, solve, sub
from armsync.models.base import ArmModel, Array
from armsync.models.opspace import damped_pinv, dls_inverse, is_square


class VirtualOutput(NamedTuple):
    """Outputs and state derivative of the virtual manipulator at one instant."""

    dq_v: Array
    dz: Array
    x_v: Array
    dx_v: Array
    e_v: Array


@register_jitable
def virtual_law(x_v: Array, J_v: Array, x_m: Array, z: Array, L1: Array, L2: Array,
                dls_threshold: float, pinv_damping: float
                ) -> tuple[Array, Array, Array, Array]:
    """Eq. (8), (10), (11), (19): ``(dq_v, dz, dx_v, e_v)`` (pure, compiled).

    ``x_v = d_m(q_v)`` and ``J_v = J_m(q_v)`` come from the leader's kinematics;
    ``dls_threshold > 0`` inverts ``J_v`` by damped least squares near singularities;
    a wide ``J_v`` (``n_m > m``) by the damped pseudo-inverse with ``pinv_damping``.
    """
    e_v = sub(x_v, x_m)  # (8)
    dx_v = sub(neg(mv(L1, e_v)), mv(L2, z))  # (19)
    if not is_square(J_v):
        dq_v = mv(damped_pinv(J_v, pinv_damping), dx_v)  # (10), least-norm, damped
    elif dls_threshold > 0.0:
        dq_v = mv(dls_inverse(J_v, dls_threshold), dx_v)  # (10), damped near singularities
    else:
        dq_v = solve(J_v, dx_v)  # (10), i.e. J_m(q_v) dq_v = dx_v of (6)
    dz = fresh(e_v)  # (11)
    return dq_v, dz, dx_v, e_v


@register_jitable
def virtual_posture(J_v: Array, q_v: Array, q_m: Array, pinv_damping: float, k_0: float
                    ) -> Array:
    """``(I - J^+ J_v) k_0 (q_m - q_v)``: the null-space rate of a redundant copy (pure).

    ``J^+`` is the damped pseudo-inverse of (10); the term moves ``q_v`` towards the
    measured leader configuration without changing ``J_v dq_v`` (up to the damping).
    """
    r = scale(k_0, sub(q_m, q_v))
    return sub(r, mv(damped_pinv(J_v, pinv_damping), mv(J_v, r)))


@register_jitable
def virtual_euler(q_v: Array, z: Array, dq_v: Array, dz: Array, h: float
                  ) -> tuple[Array, Array]:
    """Forward Euler of (10)-(11) over ``h`` seconds: the discrete-time observer update."""
    return add(q_v, scale(h, dq_v)), add(z, scale(h, dz))  # (10), (11)


def virtual_manipulator(
    kinematics: ArmModel, gains: VirtualGains, q_v: Array, z: Array, x_m: Array,
    dls_threshold: float = 0.0,
) -> VirtualOutput:
    """:func:`virtual_law` for any :class:`ArmModel` (only its kinematics are used).

    A redundant leader's copy also needs :func:`virtual_posture` (with ``q_m``), which
    the composed controller step adds (:mod:`armsync.control.sync`); here it is left out.
    """
    x_v = kinematics.fk(q_v)
    dq_v, dz, dx_v, e_v = virtual_law(x_v, kinematics.jacobian(q_v), x_m, z, gains.L1,
                                      gains.L2, dls_threshold, gains.pinv_damping)
    return VirtualOutput(dq_v, dz, x_v, dx_v, e_v)
