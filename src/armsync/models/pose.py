r"""Pose coordinates of a frame: position plus ZYX Euler angles about a reference rotation.

``x = (p, phi)`` with ``R_ref^T R = Rz(alpha) Ry(beta) Rx(gamma)``; the analytical
Jacobian is ``J = [J_v; T(phi)^-1 R_ref^T J_w]`` for the geometric Jacobian
``J6 = [J_v; J_w]`` (``LOCAL_WORLD_ALIGNED``) and ``omega = T(phi) dphi``. These pure
functions on arrays are the only implementation: :class:`~armsync.models.pinocchio_arm.
PinocchioArm` calls them from numpy, and the compiled 6-DOF controller step
(:mod:`armsync.fast.pose`) compiles the same source.

References
----------
.. [1] B. Siciliano, L. Sciavicco, L. Villani, G. Oriolo, *Robotics: Modelling, Planning
   and Control*, Springer, 2009, Sect. 3.6 (analytical Jacobian).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba.extending import register_jitable

from armsync.models.base import Array


@register_jitable
def zyx_from_matrix(R: Array) -> Array:
    """ZYX Euler angles ``(alpha, beta, gamma)`` with ``R = Rz(alpha) Ry(beta) Rx(gamma)``."""
    beta = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    alpha = math.atan2(R[1, 0], R[0, 0])
    gamma = math.atan2(R[2, 1], R[2, 2])
    return np.array([alpha, beta, gamma])


def matrix_from_zyx(phi: Array) -> Array:
    """Rotation matrix ``Rz(alpha) Ry(beta) Rx(gamma)``."""
    a, b, c = phi
    ca, sa, cb, sb, cc, sc = (math.cos(a), math.sin(a), math.cos(b), math.sin(b),
                              math.cos(c), math.sin(c))
    return np.array([[ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
                     [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
                     [-sb, cb * sc, cb * cc]])


@register_jitable
def zyx_rate_matrix(phi: Array) -> Array:
    """``T(phi)`` with ``omega = T(phi) dphi`` (omega in the fixed frame)."""
    a, b = phi[0], phi[1]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    return np.array([[0.0, -sa, ca * cb], [0.0, ca, sa * cb], [1.0, 0.0, -sb]])


@register_jitable
def zyx_rate_matrix_dot(phi: Array, dphi: Array) -> Array:
    """Time derivative of :func:`zyx_rate_matrix` along ``dphi``."""
    a, b = phi[0], phi[1]
    da, db = dphi[0], dphi[1]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    return np.array([[0.0, -ca * da, -sa * cb * da - ca * sb * db],
                     [0.0, -sa * da, ca * cb * da - sa * sb * db],
                     [0.0, 0.0, -cb * db]])


@register_jitable
def pose_of(H: Array, R_ref: Array) -> Array:
    """``x = (p, zyx(R_ref^T R))`` of the homogeneous placement ``H`` (4x4)."""
    x = np.empty(6)
    x[:3] = H[:3, 3]
    x[3:] = zyx_from_matrix(np.ascontiguousarray(R_ref.T) @ np.ascontiguousarray(H[:3, :3]))
    return x


@register_jitable
def pose_jacobian(J6: Array, phi: Array, R_ref: Array) -> Array:
    """Analytical Jacobian ``[J_v; T(phi)^-1 R_ref^T J_w]`` (6 x n)."""
    J = np.empty((6, J6.shape[1]))
    J[:3] = J6[:3]
    J[3:] = np.linalg.solve(zyx_rate_matrix(phi),
                            np.ascontiguousarray(R_ref.T) @ np.ascontiguousarray(J6[3:]))
    return J


@register_jitable
def pose_jacobian_dot(J: Array, dJ6: Array, phi: Array, dq: Array, R_ref: Array) -> Array:
    """Time derivative of :func:`pose_jacobian` along ``dq``, given ``J`` itself.

    ``d/dt (T^-1 J_w) = T^-1 (R_ref^T dJ_w - dT T^-1 J_w)``.
    """
    J_phi = np.ascontiguousarray(J[3:])
    T = zyx_rate_matrix(phi)
    dT = zyx_rate_matrix_dot(phi, J_phi @ dq)
    dJ = np.empty((6, J.shape[1]))
    dJ[:3] = dJ6[:3]
    dJ[3:] = np.linalg.solve(T, np.ascontiguousarray(R_ref.T) @ np.ascontiguousarray(dJ6[3:])
                             - dT @ J_phi)
    return dJ


@register_jitable
def pose_terms(H: Array, J6: Array, dJ6: Array, dq: Array, R_ref: Array
               ) -> tuple[Array, Array, Array]:
    """``(x, J, dJ)`` of the pose coordinates from Pinocchio's frame quantities."""
    x = pose_of(H, R_ref)
    J = pose_jacobian(J6, x[3:], R_ref)
    return x, J, pose_jacobian_dot(J, dJ6, x[3:], dq, R_ref)


# -- operational coordinates that are rows of the pose (issue 15's choices) ---------------
#: The pose rows of a coordinate choice, as the compiled functions take them.
Rows = npt.NDArray[np.int64]

# ``rows`` is an int array of the pose rows an arm is controlled in (increasing, distinct;
# :func:`armsync.models.coordinates.pose_rows`). Positions only (every row < 3) need no
# angle: ``x``, ``J``, ``dJ`` are then rows of the frame's position and of ``J6``, ``dJ6``
# themselves, so no Euler-angle rate matrix is formed (and none can be singular).


@register_jitable
def angles_used(rows: Rows) -> bool:
    """Whether a choice of pose rows holds an angle (a row of 3 or more)."""
    return rows[-1] >= 3


@register_jitable
def coordinates_of(H: Array, R_ref: Array, rows: Rows) -> Array:
    """The coordinates ``x`` (rows of :func:`pose_of`) of the placement ``H``."""
    if not angles_used(rows):
        x = np.empty(len(rows))
        for i in range(len(rows)):
            x[i] = H[rows[i], 3]
        return x
    return pose_of(H, R_ref)[rows]


@register_jitable
def coordinate_kinematics(H: Array, J6: Array, R_ref: Array, rows: Rows
                          ) -> tuple[Array, Array]:
    """``(x, J)``: the coordinates and their analytical Jacobian (rows of the pose's)."""
    if not angles_used(rows):
        return coordinates_of(H, R_ref, rows), np.ascontiguousarray(J6[rows])
    x = pose_of(H, R_ref)
    return x[rows], np.ascontiguousarray(pose_jacobian(J6, x[3:], R_ref)[rows])


@register_jitable
def coordinate_terms(H: Array, J6: Array, dJ6: Array, dq: Array, R_ref: Array, rows: Rows
                     ) -> tuple[Array, Array, Array]:
    """``(x, J, dJ)`` of the coordinates from Pinocchio's frame quantities."""
    if not angles_used(rows):
        return (coordinates_of(H, R_ref, rows), np.ascontiguousarray(J6[rows]),
                np.ascontiguousarray(dJ6[rows]))
    x, J, dJ = pose_terms(H, J6, dJ6, dq, R_ref)
    return x[rows], np.ascontiguousarray(J[rows]), np.ascontiguousarray(dJ[rows])


@register_jitable
def smallest_singular_value(A: Array) -> float:
    """``sigma_min`` of ``A`` (``min(rows, columns)`` singular values)."""
    return np.linalg.svd(np.ascontiguousarray(A))[1][-1]  # numba: no compute_uv


@register_jitable
def coordinate_singularity(H: Array, J6: Array, R_ref: Array, rows: Rows) -> float:
    """The singularity measure of an arm in these coordinates.

    The whole pose: ``min(sigma_min(J6), |cos beta|)`` (the geometric Jacobian, and the
    pitch ``beta`` where the ZYX angles are singular); a subset: ``sigma_min`` of the
    rows of the analytical Jacobian, with ``|cos beta|`` if an angle is among them.
    """
    if len(rows) == 6:
        return min(smallest_singular_value(J6), abs(math.cos(pose_of(H, R_ref)[4])))
    x, J = coordinate_kinematics(H, J6, R_ref, rows)
    s = smallest_singular_value(J)
    if not angles_used(rows):
        return s
    return min(s, abs(math.cos(pose_of(H, R_ref)[4])))
