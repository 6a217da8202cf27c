r"""Operational-space (Khatib) dynamics derived from any joint-space model.

With ``dx = J dq`` and ``ddx = J ddq + dJ dq`` the joint-space model (1) of [1]_
becomes the operational-space model (3)

.. math::
    M_x \ddot x + C_x \dot x + F_x \dot x + g_x = \tau_x,\qquad \tau_q = J^T \tau_x,

    M_x = J^{-T} M J^{-1},\quad C_x = J^{-T}(C - M J^{-1} \dot J) J^{-1},\quad
    F_x = J^{-T} F J^{-1},\quad g_x = J^{-T} g.

This ``C_x`` keeps property P2 (``dM_x/dt - 2 C_x`` skew-symmetric) when ``C`` does.
Every controller in the package takes its operational-space terms from here.

A redundant arm (``J`` is ``m x n``, ``m < n``; issue 15) takes the dynamically consistent
inverse ``Jbar = M^-1 J^T (J M^-1 J^T)^-1`` of [2]_ in place of ``J^-1``, so that
``M_x = Jbar^T M Jbar = (J M^-1 J^T)^-1`` is Khatib's ``Lambda``, and a torque
``tau_0`` acts only in the null space of the task through ``(I - J^T Jbar^T) tau_0``
(:func:`nullspace_torque`), which gives no operational acceleration. The paper's
theorems assume ``m = n`` (docs/theory.md).

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
.. [2] O. Khatib, "A unified approach for motion and force control of robot
   manipulators: the operational space formulation", IEEE J. Robot. Autom., 1987.
"""

from __future__ import annotations

from typing import NamedTuple

from numba import types
from numba.extending import overload, register_jitable

from armsync.linalg import add_diag, inv, mm, mtv, mv, sigma_min, solve, static_shape, sub, tr
from armsync.models.base import ArmModel, Array, arm_joint_dynamics


class OpSpaceTerms(NamedTuple):
    """Operational-space quantities of one arm at one state (Eq. (2)-(3) of [1]_)."""

    x: Array
    dx: Array
    J: Array
    J_inv: Array
    M_x: Array
    C_x: Array
    F_x: Array
    g_x: Array


@register_jitable
def dls_inverse(J: Array, threshold: float) -> Array:
    """``J^-1``, or the damped least-squares inverse when ``sigma_min(J) < threshold``.

    ``J^T (J J^T + lambda^2 I)^-1`` with ``lambda^2 = threshold^2 - sigma_min^2``: equal
    to the plain inverse at the threshold, bounded (by ``1 / (2 lambda)``) below it.
    ``threshold = 0`` is the plain inverse.
    """
    if threshold > 0.0:
        s_min = sigma_min(J)
        if s_min < threshold:
            lam2 = threshold**2 - s_min**2
            return mm(tr(J), inv(add_diag(mm(J, tr(J)), lam2)))
    return inv(J)


def is_square(J: Array) -> bool:
    """Whether ``J`` has as many columns as rows (a compiled constant for static shapes)."""
    return bool(J.shape[0] == J.shape[1])


@overload(is_square)
def _is_square(J):  # noqa: ANN001, ANN202
    s = static_shape(J)
    if s is None and isinstance(J, types.Array):
        return lambda J: J.shape[0] == J.shape[1]
    square = s is None or s[0] == s[1]
    return lambda J: square


@register_jitable
def damped_pinv(J: Array, damping: float) -> Array:
    """``J^T (J J^T + damping^2 I)^-1``: the damped pseudo-inverse of a wide ``J``."""
    return mm(tr(J), inv(add_diag(mm(J, tr(J)), damping * damping)))


@register_jitable
def task_inverse(J: Array, M: Array, dls_threshold: float) -> Array:
    """``J^-1`` (:func:`dls_inverse`), or the dynamically consistent ``Jbar`` if ``m < n``."""
    if is_square(J):
        return dls_inverse(J, dls_threshold)
    M_inv_JT = mm(inv(M), tr(J))
    return mm(M_inv_JT, inv(mm(J, M_inv_JT)))  # Jbar = M^-1 J^T (J M^-1 J^T)^-1


@register_jitable
def nullspace_torque(J: Array, J_inv: Array, tau_0: Array) -> Array:
    """``(I - J^T Jbar^T) tau_0``: ``tau_0`` seen only in the task's null space."""
    return sub(tau_0, mtv(J, mtv(J_inv, tau_0)))


@register_jitable
def opspace_from_joint(
    M: Array, C: Array, F: Array, g: Array, J: Array, dJ: Array, dls_threshold: float = 0.0
) -> tuple[Array, Array, Array, Array, Array]:
    """Map joint-space terms to operational space; returns ``(M_x, C_x, F_x, g_x, J^-1)``.

    Pure array function, Eq. (3). ``dls_threshold > 0`` replaces ``J^-1`` by
    :func:`dls_inverse` near singularities; a redundant arm takes ``Jbar``
    (:func:`task_inverse`) and returns it in place of ``J^-1``.
    """
    J_inv = task_inverse(J, M, dls_threshold)
    J_inv_T = tr(J_inv)
    M_x = mm(mm(J_inv_T, M), J_inv)  # (3)
    C_x = mm(mm(J_inv_T, sub(C, mm(mm(M, J_inv), dJ))), J_inv)  # (3)
    F_x = mm(mm(J_inv_T, F), J_inv)  # (3)
    g_x = mv(J_inv_T, g)  # (3)
    return M_x, C_x, F_x, g_x, J_inv


@register_jitable
def forward_dynamics(M: Array, C: Array, F: Array, g: Array, dq: Array, tau_q: Array
                     ) -> Array:
    """Eq. (1) solved for ``ddq = M^-1 (tau_q - C dq - F dq - g)``."""
    return solve(M, sub(sub(sub(tau_q, mv(C, dq)), mv(F, dq)), g))  # (1)


def opspace_terms(model: ArmModel, q: Array, dq: Array, dls_threshold: float = 0.0
                  ) -> OpSpaceTerms:
    """Operational-space dynamics of ``model`` at ``(q, dq)``, Eq. (3) of [1]_."""
    J = model.jacobian(q)
    M_x, C_x, F_x, g_x, J_inv = opspace_from_joint(
        model.mass_matrix(q),
        model.coriolis_matrix(q, dq),
        model.friction_matrix(q),
        model.gravity(q),
        J,
        model.jacobian_dot(q, dq),
        dls_threshold,
    )
    return OpSpaceTerms(model.fk(q), J @ dq, J, J_inv, M_x, C_x, F_x, g_x)


@register_jitable
def joint_torque(J: Array, tau_x: Array) -> Array:
    """Joint torques producing the operational force ``tau_x``: ``tau_q = J^T tau_x`` (3)."""
    return mtv(J, tau_x)  # (3)


def joint_acceleration(model: ArmModel, q: Array, dq: Array, tau_q: Array) -> Array:
    """Forward dynamics of Eq. (1) of ``model``: :func:`forward_dynamics` of its terms.

    The friction outside Assumption 1 (``f`` of :func:`arm_joint_dynamics`) opposes
    ``tau_q``.
    """
    M, C, F, g, f = arm_joint_dynamics(model, q, dq)
    return forward_dynamics(M, C, F, g, dq, sub(tau_q, f))
