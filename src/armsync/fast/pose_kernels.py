r"""numba glue for 6-DOF Pinocchio arms: pose coordinates, Khatib terms and the laws.

Pinocchio computes the joint-space terms (few calls, see
:meth:`armsync.models.pinocchio_arm.PinocchioArm.raw_terms`); everything after that (ZYX
angles, analytical Jacobian and its derivative, the operational-space transform, the
virtual manipulator (8), (10), (11), (19) and the follower law (21)-(28)) runs here in
one compiled call. It computes the same equations as the numpy path
(:mod:`armsync.models.pinocchio_arm`, :mod:`armsync.opspace`, :mod:`armsync.control`).

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import math

import numba
import numpy as np

jit = numba.njit(cache=True, nogil=True, error_model="numpy", boundscheck=False)


@jit
def mm(A, B):
    """``A @ B`` by loops (small matrices: no BLAS call overhead)."""
    n, k, m = A.shape[0], A.shape[1], B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for p in range(k):
            a = A[i, p]
            for j in range(m):
                out[i, j] += a * B[p, j]
    return out


@jit
def mv(A, v):
    """``A @ v`` by loops."""
    n, k = A.shape
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for p in range(k):
            acc += A[i, p] * v[p]
        out[i] = acc
    return out


@jit
def mtm(A, B):
    """``A.T @ B`` by loops."""
    k, n = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for p in range(k):
        for i in range(n):
            a = A[p, i]
            for j in range(m):
                out[i, j] += a * B[p, j]
    return out


@jit
def mtv(A, v):
    """``A.T @ v`` by loops."""
    k, n = A.shape
    out = np.zeros(n)
    for p in range(k):
        a = v[p]
        for i in range(n):
            out[i] += A[p, i] * a
    return out


@jit
def solve(A, B):
    """``A^-1 B`` (B a matrix) by Gaussian elimination with partial pivoting."""
    n = A.shape[0]
    m = B.shape[1]
    a = A.copy()
    b = B.copy()
    for c in range(n):
        piv = c
        best = abs(a[c, c])
        for r in range(c + 1, n):
            if abs(a[r, c]) > best:
                best, piv = abs(a[r, c]), r
        if piv != c:
            for j in range(n):
                a[c, j], a[piv, j] = a[piv, j], a[c, j]
            for j in range(m):
                b[c, j], b[piv, j] = b[piv, j], b[c, j]
        inv_p = 1.0 / a[c, c]
        for r in range(c + 1, n):
            f = a[r, c] * inv_p
            if f != 0.0:
                for j in range(c, n):
                    a[r, j] -= f * a[c, j]
                for j in range(m):
                    b[r, j] -= f * b[c, j]
    for c in range(n - 1, -1, -1):
        inv_p = 1.0 / a[c, c]
        for j in range(m):
            acc = b[c, j]
            for k in range(c + 1, n):
                acc -= a[c, k] * b[k, j]
            b[c, j] = acc * inv_p
    return b


@jit
def solve_v(A, v):
    """``A^-1 v``."""
    return solve(A, v.reshape(-1, 1)).ravel()


@jit
def zyx(R):
    """ZYX Euler angles of ``R`` (as ``zyx_from_matrix``)."""
    beta = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    return np.array([math.atan2(R[1, 0], R[0, 0]), beta, math.atan2(R[2, 1], R[2, 2])])


@jit
def rate_matrix(phi):
    """``T(phi)``: ``omega = T dphi``."""
    ca, sa, cb, sb = math.cos(phi[0]), math.sin(phi[0]), math.cos(phi[1]), math.sin(phi[1])
    return np.array([[0.0, -sa, ca * cb], [0.0, ca, sa * cb], [1.0, 0.0, -sb]])


@jit
def rate_matrix_dot(phi, dphi):
    """Time derivative of ``T(phi)``."""
    ca, sa, cb, sb = math.cos(phi[0]), math.sin(phi[0]), math.cos(phi[1]), math.sin(phi[1])
    da, db = dphi[0], dphi[1]
    return np.array([[0.0, -ca * da, -sa * cb * da - ca * sb * db],
                     [0.0, -sa * da, ca * cb * da - sa * sb * db],
                     [0.0, 0.0, -cb * db]])


@jit
def pose(H, R_ref):
    """``x = (p, zyx(R_ref^T R))`` from the homogeneous placement ``H``."""
    x = np.empty(6)
    x[:3] = H[:3, 3]
    x[3:] = zyx(mtm(R_ref, H[:3, :3]))
    return x


@jit
def analytic(J6, phi, R_ref):
    """Analytical Jacobian ``[J_v; T^-1 R_ref^T J_w]``."""
    J = np.empty((6, J6.shape[1]))
    J[:3] = J6[:3]
    J[3:] = solve(rate_matrix(phi), mtm(R_ref, J6[3:]))
    return J


@jit
def virtual_follower(H_m, H_v, J6_v, H, J6, dJ6, M, C, g, q_v, z, dq, G, flags, v_oracle,
                     out):
    """Eq. (8), (10), (11), (19), (21)-(28) for a 6-DOF pose-zyx pair.

    ``G`` stacks the constant 6x6 blocks L1, L2, K_p, K_d, Lambda, F (follower friction),
    diag(armature), and the two 3x3 reference rotations (leader, follower) in
    ``G[7, :3, :3]`` and ``G[7, 3:, 3:]``; ``flags = (friction in the law, law)``.
    ``out`` rows: tau, dq_v, x_m, x_v, dx_v, e_v, x, dx, e, s (each of length 6).
    """
    L1, L2, K_p, K_d, Lam = G[0], G[1], G[2], G[3], G[4]
    F, A = G[5], G[6]
    R_ref_m = np.ascontiguousarray(G[7, :3, :3])
    R_ref = np.ascontiguousarray(G[7, 3:, 3:])
    x_m = pose(H_m, R_ref_m)
    x_v = pose(H_v, R_ref_m)
    e_v = x_v - x_m  # (8)
    dx_v = -mv(L1, e_v) - mv(L2, z)  # (19)
    dq_v = solve_v(analytic(J6_v, x_v[3:], R_ref_m), dx_v)  # (10)
    x = pose(H, R_ref)
    J = analytic(J6, x[3:], R_ref)
    dx = mv(J, dq)
    T = rate_matrix(x[3:])
    dT = rate_matrix_dot(x[3:], dx[3:])
    dJ = np.empty((6, 6))
    dJ[:3] = dJ6[:3]
    dJ[3:] = solve(T, mtm(R_ref, dJ6[3:]) - mm(dT, J[3:]))
    e = x - x_v  # (21)
    de = dx - dx_v  # (21)
    dy_v = dx_v - mv(Lam, e)  # (22)
    ddy = mv(mm(L1, L1) - L2, e_v) + mv(mm(L1, L2), z) - mv(Lam, de)  # (24)
    s = dx - dy_v  # (26)
    # (28) with tau = J^T tau_x expanded, so that no J^-1 matrix is formed:
    # J^T M_x a = M J^-1 a - ..., J^T C_x v = C J^-1 v - M J^-1 dJ J^-1 v, J^T g_x = g
    if flags[1] > 0.5:  # named options: virtual-ff (1) or oracle-ff (2, diagnosis only)
        ddy = ddy + mv(L1, dx_v if flags[1] < 1.5 else v_oracle)
    rhs = np.empty((6, 2))
    rhs[:, 0] = ddy
    rhs[:, 1] = dy_v
    u = solve(J, rhs)  # J^-1 ddy, J^-1 dy_v
    u_a = np.ascontiguousarray(u[:, 0])
    u_v = np.ascontiguousarray(u[:, 1])
    Mq = M + A
    w = u_a - solve_v(J, mv(dJ, u_v))
    tau = mv(Mq, w) + mv(C, u_v) + g - mtv(J, mv(K_d, s) + mv(K_p, e))  # (28)
    if flags[0] > 0.5:
        tau = tau + mv(F, u_v)  # (28), the F(x) dy_v term
    out[0] = tau
    out[1] = dq_v
    out[2] = x_m
    out[3] = x_v
    out[4] = dx_v
    out[5] = e_v
    out[6] = x
    out[7] = dx
    out[8] = e
    out[9] = s


# controller state S6: q_v(6), z(6), dq_v(6), dz(6), t_last, started
S6_SIZE = 26


@jit
def controller_step6(H_m, H_v, J6_v, H, J6, dJ6, M, C, g, S, t, dq, G, flags, v_oracle, out,
                     D):
    """One sample of the 6-DOF follower side; ``S`` must already hold ``q_v, z`` at ``t``.

    Stores ``dq_v``, ``dz = e_v`` and ``t`` in ``S`` and the diagnostics in ``D`` in the
    order of ``armsync.controller.DIAGNOSTICS``.
    """
    virtual_follower(H_m, H_v, J6_v, H, J6, dJ6, M, C, g, S[0:6], S[6:12], dq, G, flags,
                     v_oracle, out)
    for i in range(6):
        S[12 + i] = out[1, i]
        S[18 + i] = out[5, i]
    S[24] = t
    S[25] = 1.0
    rows = (0, 2, 3, 4, 5, -1, 6, 7, 8, 9)  # tau, x_m, x_v, dx_v, e_v, z, x, dx, e, s
    for k in range(10):
        r = rows[k]
        for i in range(6):
            D[6 * k + i] = S[6 + i] if r < 0 else out[r, i]
