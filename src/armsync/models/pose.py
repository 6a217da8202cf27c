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
def zyx_rates(phi: Array, W: Array) -> Array:
    """``T(phi)^-1 W`` for a ``3 x k`` ``W``: angular velocities to ZYX angle rates.

    In closed form, column by column: from ``omega = T(phi) dphi``,
    ``dgamma = (ca wx + sa wy) / cb``, ``dbeta = -sa wx + ca wy``,
    ``dalpha = wz + sb dgamma`` (singular at ``cos(beta) = 0``).
    """
    a, b = phi[0], phi[1]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    out = np.empty((3, W.shape[1]))
    for j in range(W.shape[1]):
        wx, wy, wz = W[0, j], W[1, j], W[2, j]
        dg = (ca * wx + sa * wy) / cb
        out[0, j] = wz + sb * dg
        out[1, j] = -sa * wx + ca * wy
        out[2, j] = dg
    return out


@register_jitable
def rotate_back(R_ref: Array, A: Array, row0: int) -> Array:
    """``R_ref^T A[row0:row0 + 3]`` (``3 x k``): rows of ``A`` in the reference frame."""
    out = np.empty((3, A.shape[1]))
    for i in range(3):
        for j in range(A.shape[1]):
            out[i, j] = (R_ref[0, i] * A[row0, j] + R_ref[1, i] * A[row0 + 1, j]
                         + R_ref[2, i] * A[row0 + 2, j])
    return out


@register_jitable
def pose_of(H: Array, R_ref: Array) -> Array:
    """``x = (p, zyx(R_ref^T R))`` of the homogeneous placement ``H`` (4x4)."""
    x = np.empty(6)
    for i in range(3):
        x[i] = H[i, 3]
    x[3:] = zyx_from_matrix(rotate_back(R_ref, H[:3, :3], 0))
    return x


@register_jitable
def pose_jacobian(J6: Array, phi: Array, R_ref: Array) -> Array:
    """Analytical Jacobian ``[J_v; T(phi)^-1 R_ref^T J_w]`` (6 x n)."""
    J = np.empty((6, J6.shape[1]))
    J[:3] = J6[:3]
    J[3:] = zyx_rates(phi, rotate_back(R_ref, J6, 3))
    return J


@register_jitable
def pose_jacobian_dot(J: Array, dJ6: Array, phi: Array, dq: Array, R_ref: Array) -> Array:
    """Time derivative of :func:`pose_jacobian` along ``dq``, given ``J`` itself.

    ``d/dt (T^-1 J_w) = T^-1 (R_ref^T dJ_w - dT T^-1 J_w)``.
    """
    n = J.shape[1]
    dphi = np.zeros(3)
    for i in range(3):
        for j in range(n):
            dphi[i] += J[3 + i, j] * dq[j]
    dT = zyx_rate_matrix_dot(phi, dphi)
    W = rotate_back(R_ref, dJ6, 3)
    for i in range(3):
        for j in range(n):
            W[i, j] -= dT[i, 0] * J[3, j] + dT[i, 1] * J[4, j] + dT[i, 2] * J[5, j]
    dJ = np.empty((6, n))
    dJ[:3] = dJ6[:3]
    dJ[3:] = zyx_rates(phi, W)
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
def sigma_min_floor(A: Array) -> float:
    """A lower bound of ``sigma_min(A)``, within a factor ``sqrt(k)``, without an SVD.

    With ``G = A A^T`` (``k x k``, the smaller side of ``A``), ``tr G^-1 = sum 1/sigma_i^2``
    lies between ``1/sigma_min^2`` and ``k/sigma_min^2``, so ``1/sqrt(tr G^-1) <=
    sigma_min``. ``tr G^-1`` is the squared Frobenius norm of ``L^-1`` for the Cholesky
    factor ``G = L L^T`` (a few hundred flops for ``k = 6``); 0 when ``G`` is not
    positive definite in floating point (then only the SVD can tell).
    """
    r, c = A.shape
    k = min(r, c)
    G = np.empty((k, k))
    for i in range(k):
        for j in range(i + 1):
            acc = 0.0
            if r <= c:
                for p in range(c):
                    acc += A[i, p] * A[j, p]
            else:
                for p in range(r):
                    acc += A[p, i] * A[p, j]
            G[i, j] = acc
    L = np.zeros((k, k))  # Cholesky, lower triangle
    for j in range(k):
        d = G[j, j]
        for p in range(j):
            d -= L[j, p] * L[j, p]
        if not d > 0.0:
            return 0.0
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, k):
            acc = G[i, j]
            for p in range(j):
                acc -= L[i, p] * L[j, p]
            L[i, j] = acc / L[j, j]
    total = 0.0  # ||L^-1||_F^2 by forward substitution, column by column
    col = np.empty(k)
    for j in range(k):
        for i in range(k):
            acc = 1.0 if i == j else 0.0
            for p in range(j, i):
                acc -= L[i, p] * col[p]
            col[i] = acc / L[i, i] if i >= j else 0.0
            if i >= j:
                total += col[i] * col[i]
    return 1.0 / math.sqrt(total)


@register_jitable
def screened_singularity(H: Array, J6: Array, R_ref: Array, rows: Rows, threshold: float
                         ) -> float:
    """:func:`coordinate_singularity` on the same side of ``threshold``, cheaply above it.

    Exact below ``threshold`` (or wherever the floor cannot decide); above it, a value
    ``>= threshold`` that bounds the measure from below (:func:`sigma_min_floor`). Every
    use of the measure in the compiled loops is a comparison ``measure < threshold``, which
    this decides exactly, with the SVD only near a singularity.
    """
    J = J6
    if len(rows) != 6:
        J = coordinate_kinematics(H, J6, R_ref, rows)[1]
    floor = sigma_min_floor(J)
    if floor < threshold:
        return coordinate_singularity(H, J6, R_ref, rows)
    if len(rows) == 6 or angles_used(rows):
        return min(floor, abs(math.cos(pose_of(H, R_ref)[4])))
    return floor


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
