r"""numba kernels: the paper's loop for two-link arms, on scalars, allocation-free.

Every function here is the compiled twin of a pure-numpy function elsewhere in the
package and computes the same equations in the same order of operations where it
matters (the tests compare trajectories to 1e-12):

=========================  =============================================
kernel                     numpy twin
=========================  =============================================
``_terms``                 ``models.planar2`` and ``opspace.opspace_from_joint``
``leader_torque``          :func:`armsync.control.leader.leader_torque`
``virtual_and_follower``   :func:`armsync.control.virtual.virtual_manipulator`,
                           :func:`armsync.control.follower.follower_torque`
``plant_accel``            :func:`armsync.opspace.joint_acceleration`
``path_eval``              :class:`armsync.path.TrapezoidalPath`
=========================  =============================================

2x2 matrices are 4-tuples ``(a11, a12, a21, a22)``; 2-vectors are 2-tuples. Parameters
are packed float64 vectors passed as arguments (never module globals, which numba's
cache would freeze): see :mod:`armsync.fast.pack` for the layout.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# layout of a packed arm coefficient block (same order as Planar2.coeffs)
A1, A2, B11, B12, B22, MLA, G1, G2, F1, F2 = range(10)
# offsets in the follower-side parameter vector PF
PF_CM, PF_CF, PF_L1, PF_L2, PF_KP = 0, 10, 20, 24, 28
PF_KD, PF_LAM, PF_FRIC, PF_LAW = 32, 36, 40, 41
PF_SIZE = 42
# offsets in the leader-side parameter vector PL
PL_C, PL_KP, PL_KD, PL_X0, PL_U = 0, 10, 14, 18, 20
PL_LEN, PL_V, PL_ACC, PL_TC, PL_TF = 22, 23, 24, 25, 26
PL_SIZE = 27

jit = numba.njit(cache=True, fastmath=False, nogil=True)


@jit
def mat(p, i):
    """The 2x2 matrix stored row-major at ``p[i:i+4]``."""
    return (p[i], p[i + 1], p[i + 2], p[i + 3])


@jit
def mm(A, B):
    """``A @ B``."""
    return (A[0] * B[0] + A[1] * B[2], A[0] * B[1] + A[1] * B[3],
            A[2] * B[0] + A[3] * B[2], A[2] * B[1] + A[3] * B[3])


@jit
def mv(A, v):
    """``A @ v``."""
    return (A[0] * v[0] + A[1] * v[1], A[2] * v[0] + A[3] * v[1])


@jit
def tr(A):
    """``A.T``."""
    return (A[0], A[2], A[1], A[3])


@jit
def inv(A):
    """``A^-1``."""
    det = A[0] * A[3] - A[1] * A[2]
    return (A[3] / det, -A[1] / det, -A[2] / det, A[0] / det)


@jit
def solve(A, b):
    """``A^-1 b``."""
    det = A[0] * A[3] - A[1] * A[2]
    return ((A[3] * b[0] - A[1] * b[1]) / det, (A[0] * b[1] - A[2] * b[0]) / det)


@jit
def msub(A, B):
    """``A - B``."""
    return (A[0] - B[0], A[1] - B[1], A[2] - B[2], A[3] - B[3])


@jit
def vadd(a, b):
    """``a + b``."""
    return (a[0] + b[0], a[1] + b[1])


@jit
def vsub(a, b):
    """``a - b``."""
    return (a[0] - b[0], a[1] - b[1])


@jit
def fk(c, o, q0, q1):
    """Tip position of the arm whose coefficients start at ``c[o]``, Eq. (5)."""
    q12 = q0 + q1
    return (c[o + A1] * math.cos(q0) + c[o + A2] * math.cos(q12),
            c[o + A1] * math.sin(q0) + c[o + A2] * math.sin(q12))


@jit
def jac(c, o, q0, q1):
    """Jacobian, Eq. (2)."""
    a1, a2 = c[o + A1], c[o + A2]
    s1, c1 = math.sin(q0), math.cos(q0)
    s12, c12 = math.sin(q0 + q1), math.cos(q0 + q1)
    return (-a1 * s1 - a2 * s12, -a2 * s12, a1 * c1 + a2 * c12, a2 * c12)


@jit
def _terms(c, o, q0, q1, w0, w1):
    """x, dx, J, J^-1, M_x, C_x, F_x, g_x of the arm at ``c[o]`` (Khatib, Eq. (3))."""
    a1, a2 = c[o + A1], c[o + A2]
    s1, c1 = math.sin(q0), math.cos(q0)
    s12, c12 = math.sin(q0 + q1), math.cos(q0 + q1)
    x = (a1 * c1 + a2 * c12, a1 * s1 + a2 * s12)
    J = (-a1 * s1 - a2 * s12, -a2 * s12, a1 * c1 + a2 * c12, a2 * c12)
    w12 = w0 + w1
    dJ = (-a1 * c1 * w0 - a2 * c12 * w12, -a2 * c12 * w12,
          -a1 * s1 * w0 - a2 * s12 * w12, -a2 * s12 * w12)
    cos2 = math.cos(q1)
    b12 = c[o + B12] + c[o + MLA] * cos2
    M = (c[o + B11] + 2.0 * c[o + MLA] * cos2, b12, b12, c[o + B22])
    h = -c[o + MLA] * math.sin(q1)
    C = (h * w1, h * (w0 + w1), -h * w0, 0.0)
    g2 = c[o + G2] * c12
    g = (c[o + G1] * c1 + g2, g2)
    F = (c[o + F1], 0.0, 0.0, c[o + F2])
    Ji = inv(J)
    JiT = tr(Ji)
    M_x = mm(mm(JiT, M), Ji)
    C_x = mm(mm(JiT, msub(C, mm(mm(M, Ji), dJ))), Ji)
    F_x = mm(mm(JiT, F), Ji)
    g_x = mv(JiT, g)
    dx = mv(J, (w0, w1))
    return x, dx, J, M_x, C_x, F_x, g_x


@jit
def path_eval(P, t, phase):
    """``(x_d, dx_d, ddx_d)`` of the trapezoidal path; ``phase < 0`` picks it from ``t``."""
    v, a, tc, tf, L = P[PL_V], P[PL_ACC], P[PL_TC], P[PL_TF], P[PL_LEN]
    k = phase
    if k < 0:
        if t < 0.0:
            k = 0
        elif t < tc:
            k = 1
        elif t < tf - tc:
            k = 2
        elif t < tf:
            k = 3
        else:
            k = 4
    if k == 0:
        s, ds, dds = 0.0, 0.0, 0.0
    elif k == 1:
        s, ds, dds = 0.5 * a * t * t, a * t, a
    elif k == 2:
        s, ds, dds = v * (t - 0.5 * tc), v, 0.0
    elif k == 3:
        r = tf - t
        s, ds, dds = L - 0.5 * a * r * r, a * r, -a
    else:
        s, ds, dds = L, 0.0, 0.0
    u0, u1 = P[PL_U], P[PL_U + 1]
    return ((P[PL_X0] + s * u0, P[PL_X0 + 1] + s * u1), (ds * u0, ds * u1),
            (dds * u0, dds * u1))


@jit
def leader_torque(PL, t, phase, q0, q1, w0, w1):
    """Operational-space inverse dynamics of the leader (see control.leader)."""
    x_d, dx_d, ddx_d = path_eval(PL, t, phase)
    x, dx, J, M_x, C_x, F_x, g_x = _terms(PL, PL_C, q0, q1, w0, w1)
    a = vadd(vadd(ddx_d, mv(mat(PL, PL_KD), vsub(dx_d, dx))), mv(mat(PL, PL_KP), vsub(x_d, x)))
    tau_x = vadd(vadd(vadd(mv(M_x, a), mv(C_x, dx)), mv(F_x, dx)), g_x)
    return mv(tr(J), tau_x), x_d, dx_d


@jit
def virtual_and_follower(PF, q_m0, q_m1, dx_m0, dx_m1, qv0, qv1, z0, z1, q0, q1, w0, w1):  # noqa: E501
    """Eq. (8), (10), (11), (19) and (21)-(28); returns tau, dq_v, dz and diagnostics.

    ``dx_m`` is used only by the ``oracle-ff`` law (``PF[PF_LAW] == 2``).
    """
    x_m = fk(PF, PF_CM, q_m0, q_m1)
    x_v = fk(PF, PF_CM, qv0, qv1)
    e_v = vsub(x_v, x_m)  # (8)
    L1, L2, Lam = mat(PF, PF_L1), mat(PF, PF_L2), mat(PF, PF_LAM)
    z = (z0, z1)
    dx_v = vsub((0.0, 0.0), vadd(mv(L1, e_v), mv(L2, z)))  # (19)
    dq_v = solve(jac(PF, PF_CM, qv0, qv1), dx_v)  # (10)
    x, dx, J, M_x, C_x, F_x, g_x = _terms(PF, PF_CF, q0, q1, w0, w1)
    e = vsub(x, x_v)  # (21)
    de = vsub(dx, dx_v)  # (21)
    dy_v = vsub(dx_v, mv(Lam, e))  # (22)
    ddy = vsub(vadd(mv(msub(mm(L1, L1), L2), e_v), mv(mm(L1, L2), z)), mv(Lam, de))  # (24)
    s = vsub(dx, dy_v)  # (26)
    tau_x = vsub(vsub(vadd(vadd(mv(M_x, ddy), mv(C_x, dy_v)), g_x),
                      mv(mat(PF, PF_KD), s)), mv(mat(PF, PF_KP), e))  # (28)
    if PF[PF_FRIC] > 0.5:
        tau_x = vadd(tau_x, mv(F_x, dy_v))  # (28), the F(x) dy_v term
    law = PF[PF_LAW]
    if law > 0.5:  # named options, not the paper's law
        v_ff = dx_v if law < 1.5 else (dx_m0, dx_m1)
        tau_x = vadd(tau_x, mv(M_x, mv(L1, v_ff)))
    tau = mv(tr(J), tau_x)
    return tau, dq_v, e_v, x_v, dx_v, x, dx, e, s, x_m


@jit
def plant_accel(c, o, q0, q1, w0, w1, t0, t1):
    """Forward dynamics of Eq. (1) for the arm at ``c[o]``."""
    cos2 = math.cos(q1)
    b12 = c[o + B12] + c[o + MLA] * cos2
    M = (c[o + B11] + 2.0 * c[o + MLA] * cos2, b12, b12, c[o + B22])
    h = -c[o + MLA] * math.sin(q1)
    g2 = c[o + G2] * math.cos(q0 + q1)
    r0 = t0 - (h * w1 * w0 + h * (w0 + w1) * w1) - c[o + F1] * w0 - (c[o + G1] * math.cos(q0) + g2)
    r1 = t1 - (-h * w0 * w0) - c[o + F2] * w1 - g2
    return solve(M, (r0, r1))


@jit
def rhs(t, y, phase, PL, PF, PC):
    """Continuous closed loop ``dy/dt``, ``y = (q_m, dq_m, q_v, z, q, dq)``."""
    tau_m, _, _ = leader_torque(PL, t, phase, y[0], y[1], y[2], y[3])
    Jm = jac(PL, PL_C, y[0], y[1])
    dx_m = mv(Jm, (y[2], y[3]))
    out = virtual_and_follower(PF, y[0], y[1], dx_m[0], dx_m[1], y[4], y[5], y[6], y[7],
                               y[8], y[9], y[10], y[11])
    tau, dq_v, e_v = out[0], out[1], out[2]
    ddq_m = plant_accel(PL, PL_C, y[0], y[1], y[2], y[3], tau_m[0], tau_m[1])
    ddq = plant_accel(PC, 0, y[8], y[9], y[10], y[11], tau[0], tau[1])
    dy = np.empty(12)
    dy[0], dy[1], dy[2], dy[3] = y[2], y[3], ddq_m[0], ddq_m[1]
    dy[4], dy[5], dy[6], dy[7] = dq_v[0], dq_v[1], e_v[0], e_v[1]
    dy[8], dy[9], dy[10], dy[11] = y[10], y[11], ddq[0], ddq[1]
    return dy


# ---- the embeddable controller's step and the compiled sampled-data loop --------------
# controller state vector S: q_v(2), z(2), dq_v(2), dz(2), t_last, started
S_QV, S_Z, S_DQV, S_DZ, S_T, S_STARTED = 0, 2, 4, 6, 8, 9
S_SIZE = 10
# diagnostics row D written by controller_step: tau(2), x_m, x_v, dx_v, e_v, z, x, dx, e, s
D_SIZE = 20


@jit
def controller_step(PF, S, t, q_m0, q_m1, q0, q1, w0, w1, dx_m0, dx_m1, D):  # noqa: E501
    """One sample of the follower side: advance (10)-(11) by forward Euler, then (28).

    ``S`` is updated in place; ``D`` receives the torque and the diagnostics.
    """
    if S[S_STARTED] > 0.5:
        h = t - S[S_T]
        S[S_QV] += h * S[S_DQV]
        S[S_QV + 1] += h * S[S_DQV + 1]
        S[S_Z] += h * S[S_DZ]
        S[S_Z + 1] += h * S[S_DZ + 1]
    z0, z1 = S[S_Z], S[S_Z + 1]
    tau, dq_v, e_v, x_v, dx_v, x, dx, e, s, x_m = virtual_and_follower(
        PF, q_m0, q_m1, dx_m0, dx_m1, S[S_QV], S[S_QV + 1], z0, z1, q0, q1, w0, w1)
    S[S_DQV], S[S_DQV + 1] = dq_v[0], dq_v[1]
    S[S_DZ], S[S_DZ + 1] = e_v[0], e_v[1]
    S[S_T], S[S_STARTED] = t, 1.0
    vals = (tau, x_m, x_v, dx_v, e_v, (z0, z1), x, dx, e, s)
    for i in range(10):
        D[2 * i] = vals[i][0]
        D[2 * i + 1] = vals[i][1]


@jit
def _plant_rhs(PL, PC, w, tm0, tm1, t0, t1):
    a = plant_accel(PL, PL_C, w[0], w[1], w[2], w[3], tm0, tm1)
    b = plant_accel(PC, 0, w[4], w[5], w[6], w[7], t0, t1)
    return (w[2], w[3], a[0], a[1], w[6], w[7], b[0], b[1])


@jit
def arm_rk4(c, w, t0, t1, h, substeps):
    """One arm's plant, Eq. (1), advanced in place by classical RK4 over ``h``.

    ``w = (q1, q2, dq1, dq2)``; the torque ``(t0, t1)`` is held; ``substeps`` steps of
    ``h / substeps``, each the same arithmetic as the RK4 of :func:`sampled_loop`.
    """
    dt = h / substeps
    for _ in range(substeps):
        q0, q1, w0, w1 = w[0], w[1], w[2], w[3]
        a1 = plant_accel(c, 0, q0, q1, w0, w1, t0, t1)
        a2 = plant_accel(c, 0, q0 + 0.5 * dt * w0, q1 + 0.5 * dt * w1,
                         w0 + 0.5 * dt * a1[0], w1 + 0.5 * dt * a1[1], t0, t1)
        v2 = (w0 + 0.5 * dt * a1[0], w1 + 0.5 * dt * a1[1])
        a3 = plant_accel(c, 0, q0 + 0.5 * dt * v2[0], q1 + 0.5 * dt * v2[1],
                         w0 + 0.5 * dt * a2[0], w1 + 0.5 * dt * a2[1], t0, t1)
        v3 = (w0 + 0.5 * dt * a2[0], w1 + 0.5 * dt * a2[1])
        a4 = plant_accel(c, 0, q0 + dt * v3[0], q1 + dt * v3[1],
                         w0 + dt * a3[0], w1 + dt * a3[1], t0, t1)
        v4 = (w0 + dt * a3[0], w1 + dt * a3[1])
        w[0] = q0 + (dt / 6.0) * (w0 + 2.0 * v2[0] + 2.0 * v3[0] + v4[0])
        w[1] = q1 + (dt / 6.0) * (w1 + 2.0 * v2[1] + 2.0 * v3[1] + v4[1])
        w[2] = w0 + (dt / 6.0) * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
        w[3] = w1 + (dt / 6.0) * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])


@jit
def check_block(a, b, c, d, thr, bound):
    """Failure code of one arm's block ``(q1, q2, dq1, dq2)``, and 0 (arm placeholder).

    Codes: 0 ok, 1 non-finite, 2 beyond ``bound``, 3 singular (``|sin q2| < thr``).
    """
    for v in (a, b, c, d):
        if not math.isfinite(v):
            return 1, 0
        if abs(v) > bound:
            return 2, 0
    if abs(math.sin(b)) < thr:
        return 3, 0
    return 0, 0


@jit
def sampled_loop(PL, PF, PC, S, w, times, substeps, thr, bound, out):  # noqa: E501
    """The sampled-data loop; ``w = (q_m, dq_m, q, dq)`` and ``S`` are advanced in place.

    ``out[k]`` receives, in order, x_d, dx_d, x_m, dx_m, x_v, dx_v, x, dx, e_v, z, e, s,
    q_m, dq_m, q_v, q, dq, tau_m, tau (the order of ``armsync.result.SIGNALS``).
    Returns ``(samples filled, failure code, arm index)``: code 0 none, 1 non-finite,
    2 beyond ``bound``, 3 singular (``|sin q2| < thr``); arm 0 leader, 1 virtual,
    2 follower.
    """
    D = np.empty(D_SIZE)
    k1 = np.empty(8)
    k2 = np.empty(8)
    k3 = np.empty(8)
    wt = np.empty(8)
    n = times.size
    for k in range(n):
        t = times[k]
        code, arm = check_block(w[0], w[1], w[2], w[3], thr, bound)
        if code == 0:
            code, arm = check_block(w[4], w[5], w[6], w[7], thr, bound)
            arm = 2
        if code != 0:
            return k, code, arm
        tau_m, x_d, dx_d = leader_torque(PL, t, -1, w[0], w[1], w[2], w[3])
        dx_m = mv(jac(PL, PL_C, w[0], w[1]), (w[2], w[3]))
        controller_step(PF, S, t, w[0], w[1], w[4], w[5], w[6], w[7], dx_m[0], dx_m[1], D)
        code, arm = check_block(S[S_QV], S[S_QV + 1], S[S_Z], S[S_Z + 1], thr, bound)
        if code != 0:
            return k, code, 1
        row = out[k]
        vals = ((x_d[0], x_d[1]), (dx_d[0], dx_d[1]), (D[2], D[3]), dx_m, (D[4], D[5]),
                (D[6], D[7]), (D[12], D[13]), (D[14], D[15]), (D[8], D[9]), (D[10], D[11]),
                (D[16], D[17]), (D[18], D[19]), (w[0], w[1]), (w[2], w[3]),
                (S[S_QV], S[S_QV + 1]), (w[4], w[5]), (w[6], w[7]), tau_m, (D[0], D[1]))
        for i in range(19):
            row[2 * i] = vals[i][0]
            row[2 * i + 1] = vals[i][1]
        if k == n - 1:
            break
        h = (times[k + 1] - t) / substeps
        t0, t1 = D[0], D[1]
        for _ in range(substeps):  # RK4, torques held (ZOH)
            r1 = _plant_rhs(PL, PC, w, tau_m[0], tau_m[1], t0, t1)
            for i in range(8):
                k1[i] = r1[i]
                wt[i] = w[i] + 0.5 * h * r1[i]
            r2 = _plant_rhs(PL, PC, wt, tau_m[0], tau_m[1], t0, t1)
            for i in range(8):
                k2[i] = r2[i]
                wt[i] = w[i] + 0.5 * h * r2[i]
            r3 = _plant_rhs(PL, PC, wt, tau_m[0], tau_m[1], t0, t1)
            for i in range(8):
                k3[i] = r3[i]
                wt[i] = w[i] + h * r3[i]
            r4 = _plant_rhs(PL, PC, wt, tau_m[0], tau_m[1], t0, t1)
            for i in range(8):
                w[i] = w[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + r4[i])
    return n, 0, 0


@jit
def signals_at(t, y, PL, PF, row):
    """The recorded signals of the continuous loop at one sample (order of SIGNALS)."""
    tau_m, x_d, dx_d = leader_torque(PL, t, -1, y[0], y[1], y[2], y[3])
    dx_m = mv(jac(PL, PL_C, y[0], y[1]), (y[2], y[3]))
    tau, dq_v, e_v, x_v, dx_v, x, dx, e, s, x_m = virtual_and_follower(
        PF, y[0], y[1], dx_m[0], dx_m[1], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11])
    vals = (x_d, dx_d, x_m, dx_m, x_v, dx_v, x, dx, e_v, (y[6], y[7]), e, s,
            (y[0], y[1]), (y[2], y[3]), (y[4], y[5]), (y[8], y[9]), (y[10], y[11]), tau_m, tau)
    for i in range(19):
        row[2 * i] = vals[i][0]
        row[2 * i + 1] = vals[i][1]
