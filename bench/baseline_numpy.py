"""The straightforward numpy + scipy implementation a user would write (benchmark baseline).

The paper's Sect. 6 loop, written directly: 2x2 numpy matrices, ``np.linalg.inv``,
``solve_ivp`` for the continuous loop and a Python loop with RK4 for the 1 kHz sampled
one. Same equations and parameters as ``armsync`` (checked against it in the benchmark).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

G = 9.81


def arm(a: float) -> dict[str, float]:
    m_l, l, I_l, k_r, m_m, I_m, F = 50.0, 0.5, 10.0, 100.0, 5.0, 0.001, 100.0**2 * (0.001 + 0.4)
    return {"a": a, "b11": I_l + m_l * l**2 + k_r**2 * I_m + I_l + m_l * (a**2 + l**2) + I_m
            + m_m * a**2, "b12": I_l + m_l * l**2 + k_r * I_m, "b22": I_l + m_l * l**2
            + k_r**2 * I_m, "h": m_l * a * l, "g1": (m_l * l + m_m * a + m_l * a) * G,
            "g2": m_l * l * G, "F": F}


def fk(p, q):  # type: ignore[no-untyped-def]
    a = p["a"]
    return np.array([a * np.cos(q[0]) + a * np.cos(q[0] + q[1]),
                     a * np.sin(q[0]) + a * np.sin(q[0] + q[1])])


def jac(p, q):  # type: ignore[no-untyped-def]
    a = p["a"]
    s1, c1, s12, c12 = np.sin(q[0]), np.cos(q[0]), np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([[-a * s1 - a * s12, -a * s12], [a * c1 + a * c12, a * c12]])


def jdot(p, q, dq):  # type: ignore[no-untyped-def]
    a = p["a"]
    s1, c1, s12, c12 = np.sin(q[0]), np.cos(q[0]), np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    w = dq[0] + dq[1]
    return np.array([[-a * c1 * dq[0] - a * c12 * w, -a * c12 * w],
                     [-a * s1 * dq[0] - a * s12 * w, -a * s12 * w]])


def dyn(p, q, dq):  # type: ignore[no-untyped-def]
    c2 = np.cos(q[1])
    M = np.array([[p["b11"] + 2 * p["h"] * c2, p["b12"] + p["h"] * c2],
                  [p["b12"] + p["h"] * c2, p["b22"]]])
    h = -p["h"] * np.sin(q[1])
    C = np.array([[h * dq[1], h * (dq[0] + dq[1])], [-h * dq[0], 0.0]])
    g = np.array([p["g1"] * np.cos(q[0]) + p["g2"] * np.cos(q[0] + q[1]),
                  p["g2"] * np.cos(q[0] + q[1])])
    return M, C, p["F"] * np.eye(2), g


def opspace(p, q, dq):  # type: ignore[no-untyped-def]
    J, dJ = jac(p, q), jdot(p, q, dq)
    M, C, F, g = dyn(p, q, dq)
    Ji = np.linalg.inv(J)
    return (J, Ji.T @ M @ Ji, Ji.T @ (C - M @ Ji @ dJ) @ Ji, Ji.T @ F @ Ji, Ji.T @ g)


def path(t):  # type: ignore[no-untyped-def]
    x0, x1 = np.array([0.2, 0.2]), np.array([0.1, -0.6])
    L = np.linalg.norm(x1 - x0)
    u, tc, tf = (x1 - x0) / L, 5.0, 25.0
    v = L / (tf - tc)
    a = v / tc
    if t < tc:
        s, ds, dds = 0.5 * a * t * t, a * t, a
    elif t < tf - tc:
        s, ds, dds = v * (t - 0.5 * tc), v, 0.0
    elif t < tf:
        s, ds, dds = L - 0.5 * a * (tf - t) ** 2, a * (tf - t), -a
    else:
        s, ds, dds = L, 0.0, 0.0
    return x0 + s * u, ds * u, dds * u


LEAD, FOLL = arm(1.0), arm(1.2)
I2 = np.eye(2)


def laws(t, q_m, dq_m, q_v, z, q, dq):  # type: ignore[no-untyped-def]
    xd, dxd, ddxd = path(t)
    J, Mx, Cx, Fx, gx = opspace(LEAD, q_m, dq_m)
    x_m, dx_m = fk(LEAD, q_m), J @ dq_m
    tau_m = J.T @ (Mx @ (ddxd + 150 * (dxd - dx_m) + 200 * (xd - x_m)) + (Cx + Fx) @ dx_m + gx)
    e_v = fk(LEAD, q_v) - x_m
    dx_v = -e_v - z
    dq_v = np.linalg.solve(jac(LEAD, q_v), dx_v)
    J, Mx, Cx, Fx, gx = opspace(FOLL, q, dq)
    x, dx = fk(FOLL, q), J @ dq
    e, de = x - fk(LEAD, q_v), dx - dx_v
    dyv = dx_v - 0.1 * e
    ddy = (I2 - I2) @ e_v + z - 0.1 * de
    s = dx - dyv
    tau = J.T @ (Mx @ ddy + Cx @ dyv + Fx @ dyv + gx - 450 * s - 700 * e)
    return tau_m, tau, dq_v, e_v


def accel(p, q, dq, tau):  # type: ignore[no-untyped-def]
    M, C, F, g = dyn(p, q, dq)
    return np.linalg.solve(M, tau - C @ dq - F @ dq - g)


def ik(p, x):  # type: ignore[no-untyped-def]
    a = p["a"]
    c2 = (x @ x - 2 * a * a) / (2 * a * a)
    q2 = np.arccos(c2)
    return np.array([np.arctan2(x[1], x[0]) - np.arctan2(a * np.sin(q2), a + a * c2), q2])


def y0():  # type: ignore[no-untyped-def]
    z = np.zeros(2)
    return np.concatenate([ik(LEAD, np.array([0.7, 0.2])), z, ik(LEAD, np.array([0.9, 0.0])), z,
                           ik(FOLL, np.array([0.5, 0.5])), z])


def rhs(t, y):  # type: ignore[no-untyped-def]
    q_m, dq_m, q_v, z, q, dq = y[0:2], y[2:4], y[4:6], y[6:8], y[8:10], y[10:12]
    tau_m, tau, dq_v, e_v = laws(t, q_m, dq_m, q_v, z, q, dq)
    return np.concatenate([dq_m, accel(LEAD, q_m, dq_m, tau_m), dq_v, e_v, dq,
                           accel(FOLL, q, dq, tau)])


def continuous(t_end: float = 30.0):  # type: ignore[no-untyped-def]
    t = np.arange(int(t_end * 1000) + 1) / 1000.0
    sol = solve_ivp(rhs, (0.0, t_end), y0(), method="Radau", t_eval=t, rtol=1e-10, atol=1e-12)
    return sol.t, sol.y.T


def sampled(t_end: float = 30.0, substeps: int = 2):  # type: ignore[no-untyped-def]
    n = int(t_end * 1000) + 1
    times = np.arange(n) / 1000.0
    y = y0()
    out = np.empty((n, 12))
    for k, t in enumerate(times):
        out[k] = y
        if k == n - 1:
            break
        q_m, dq_m, q_v, z, q, dq = y[0:2], y[2:4], y[4:6], y[6:8], y[8:10], y[10:12]
        tau_m, tau, dq_v, e_v = laws(t, q_m, dq_m, q_v, z, q, dq)
        w = np.concatenate([q_m, dq_m, q, dq])
        h = (times[k + 1] - t) / substeps

        def f(w):  # type: ignore[no-untyped-def]
            return np.concatenate([w[2:4], accel(LEAD, w[0:2], w[2:4], tau_m), w[6:8],
                                   accel(FOLL, w[4:6], w[6:8], tau)])
        for _ in range(substeps):
            k1 = f(w)
            k2 = f(w + 0.5 * h * k1)
            k3 = f(w + 0.5 * h * k2)
            k4 = f(w + h * k3)
            w = w + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y = np.concatenate([w[0:4], q_v + (times[k + 1] - t) * dq_v,
                            z + (times[k + 1] - t) * e_v, w[4:8]])
    return times, out
