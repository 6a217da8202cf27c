"""Independent continuous-time reference for Kyrkjebo & Pettersen, Sect. 6 (test oracle).

Written from the issue text and the paper alone, by a separate author who did not see
the armsync package, and kept here verbatim apart from this header and the removal of
its command-line driver: the tests compare armsync's metrics and time series with it.
Do not "fix" it to match armsync; a disagreement is a finding.

Formulation (mathematically equivalent to the Khatib operational-space form):
  leader:   qdd_m = J^-1 (xdd_d + Kd(xd_d - xd_m) + Kp(x_d - x_m) - Jdot qd_m),
            tau_m = M qdd_m + (C + F) qd_m + g     (exact inverse dynamics)
  virtual:  qd_v = -J_m(q_v)^-1 (L1 e_v + L2 z),  zdot = e_v
  follower: tau = J^T tau_x with tau_x from (28), evaluated as
            tau = M J^-1 (ydd'_v - Jdot J^-1 yd_v) + (C + Fc) J^-1 yd_v + g - J^T (Kd s + Kp e)
            (checked against the explicit M_x, C_x, F_x, g_x form in post-processing)
All 2x2 algebra is written out with floats (math module) for speed.
State y = [q_m(2), qd_m(2), q_v(2), z(2), q(2), qd(2)].
"""
import json, math, sys, time
import numpy as np
from scipy.integrate import solve_ivp

G = 9.81

def arm_params(a=1.0, drive="voltage"):
    p = dict(a1=a, a2=a, l1=0.5, l2=0.5, m_l1=50.0, m_l2=50.0, I_l1=10.0, I_l2=10.0,
             k_r1=100.0, k_r2=100.0, m_m1=5.0, m_m2=5.0, I_m1=0.001, I_m2=0.001,
             F_m=0.001, R_a=10.0, k_t=2.0, k_v=2.0)
    kr = p["k_r1"]
    if drive == "voltage":
        p["F"] = (kr ** 2 * (p["F_m"] + p["k_t"] * p["k_v"] / p["R_a"]),) * 2
    elif drive == "torque":
        p["F"] = (kr ** 2 * p["F_m"],) * 2
    else:
        raise ValueError(drive)
    # precomputed constants
    p["b11c"] = (p["I_l1"] + p["m_l1"] * p["l1"] ** 2 + p["k_r1"] ** 2 * p["I_m1"] + p["I_l2"]
                 + p["m_l2"] * (p["a1"] ** 2 + p["l2"] ** 2) + p["I_m2"] + p["m_m2"] * p["a1"] ** 2)
    p["b12c"] = p["I_l2"] + p["m_l2"] * p["l2"] ** 2 + p["k_r2"] * p["I_m2"]
    p["b22"] = p["I_l2"] + p["m_l2"] * p["l2"] ** 2 + p["k_r2"] ** 2 * p["I_m2"]
    p["hc"] = p["m_l2"] * p["a1"] * p["l2"]
    p["g1c"] = (p["m_l1"] * p["l1"] + p["m_m2"] * p["a1"] + p["m_l2"] * p["a1"]) * G
    p["g2c"] = p["m_l2"] * p["l2"] * G
    return p

# ---------------- model terms (float, closed form) ----------------
def fk(p, q1, q2):
    a1, a2 = p["a1"], p["a2"]
    return (a1 * math.cos(q1) + a2 * math.cos(q1 + q2), a1 * math.sin(q1) + a2 * math.sin(q1 + q2))

def jac(p, q1, q2):
    a1, a2 = p["a1"], p["a2"]
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    return (-a1 * s1 - a2 * s12, -a2 * s12, a1 * c1 + a2 * c12, a2 * c12)

def jacdot(p, q1, q2, d1, d2):
    a1, a2 = p["a1"], p["a2"]
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    d12 = d1 + d2
    return (-a1 * c1 * d1 - a2 * c12 * d12, -a2 * c12 * d12,
            -a1 * s1 * d1 - a2 * s12 * d12, -a2 * s12 * d12)

def mass(p, q2):
    c2 = math.cos(q2)
    b11 = p["b11c"] + 2.0 * p["hc"] * c2
    b12 = p["b12c"] + p["hc"] * c2
    return (b11, b12, b12, p["b22"])

def cor(p, q2, d1, d2):
    h = -p["hc"] * math.sin(q2)
    return (h * d2, h * (d1 + d2), -h * d1, 0.0)

def grav(p, q1, q2):
    c12 = math.cos(q1 + q2)
    return (p["g1c"] * math.cos(q1) + p["g2c"] * c12, p["g2c"] * c12)

def mv(A, v):
    return (A[0] * v[0] + A[1] * v[1], A[2] * v[0] + A[3] * v[1])

def mtv(A, v):  # A^T v
    return (A[0] * v[0] + A[2] * v[1], A[1] * v[0] + A[3] * v[1])

def solve2(A, b):
    det = A[0] * A[3] - A[1] * A[2]
    return ((A[3] * b[0] - A[1] * b[1]) / det, (-A[2] * b[0] + A[0] * b[1]) / det)

# ---------------- desired path ----------------
class Path:
    def __init__(self, p0=(0.2, 0.2), pf=(0.1, -0.6), tf=25.0, tc=5.0, vmax=1.0):
        self.p0 = np.array(p0); self.pf = np.array(pf)
        d = self.pf - self.p0
        self.L = float(np.linalg.norm(d)); self.u = d / self.L
        self.tf, self.tc = tf, tc
        self.v = self.L / (tf - tc); self.acc = self.v / tc
        assert self.v <= vmax and 2 * tc <= tf

    def sdd(self, t):  # right-continuous at the switching instants
        if t < self.tc: return self.acc
        if t < self.tf - self.tc: return 0.0
        if t < self.tf: return -self.acc
        return 0.0

    def s(self, t):
        tc, tf, a, v, L = self.tc, self.tf, self.acc, self.v, self.L
        if t < tc: return 0.5 * a * t * t, a * t, a
        if t < tf - tc: return v * (t - 0.5 * tc), v, 0.0
        if t < tf:
            r = tf - t; return L - 0.5 * a * r * r, a * r, -a
        return L, 0.0, 0.0

    def __call__(self, t):
        s, sd, sdd = self.s(t)
        u = self.u
        return (self.p0[0] + s * u[0], self.p0[1] + s * u[1]), (sd * u[0], sd * u[1]), (sdd * u[0], sdd * u[1])

def ik(p, x, y):
    a1, a2 = p["a1"], p["a2"]
    c2 = (x * x + y * y - a1 * a1 - a2 * a2) / (2 * a1 * a2)
    q2 = math.acos(c2)  # elbow in (0, pi)
    q1 = math.atan2(y, x) - math.atan2(a2 * math.sin(q2), a1 + a2 * c2)
    return q1, q2

# ---------------- closed loop ----------------
class Loop:
    def __init__(self, leader, follower, follower_ctrl_F, path,
                 KpL=200.0, KdL=150.0, L1=1.0, L2=1.0, Kp=700.0, Kd=450.0, Lam=0.1):
        self.pm, self.pf, self.Fc, self.path = leader, follower, follower_ctrl_F, path
        self.KpL, self.KdL, self.L1, self.L2, self.Kp, self.Kd, self.Lam = KpL, KdL, L1, L2, Kp, Kd, Lam

    def evaluate(self, t, y):
        """Returns (dy, tau_m, tau, extras)."""
        pm, pf = self.pm, self.pf
        qm1, qm2, dm1, dm2, qv1, qv2, z1, z2, q1, q2, d1, d2 = y
        # ----- leader: operational-space inverse dynamics with exact model
        xd, xdd, xddd = self.path(t)
        xm = fk(pm, qm1, qm2)
        Jm = jac(pm, qm1, qm2)
        dxm = mv(Jm, (dm1, dm2))
        Jdm = jacdot(pm, qm1, qm2, dm1, dm2)
        jd = mv(Jdm, (dm1, dm2))
        aL = tuple(xddd[i] + self.KdL * (xdd[i] - dxm[i]) + self.KpL * (xd[i] - xm[i]) - jd[i] for i in range(2))
        qddm = solve2(Jm, aL)
        Mm = mass(pm, qm2); Cm = cor(pm, qm2, dm1, dm2); gm = grav(pm, qm1, qm2); Fm = pm["F"]
        Mq = mv(Mm, qddm); Cq = mv(Cm, (dm1, dm2))
        tau_m = tuple(Mq[i] + Cq[i] + Fm[i] * (dm1, dm2)[i] + gm[i] for i in range(2))
        # ----- virtual manipulator (leader kinematics)
        xv = fk(pm, qv1, qv2)
        ev = (xv[0] - xm[0], xv[1] - xm[1])
        dxv = (-self.L1 * ev[0] - self.L2 * z1, -self.L1 * ev[1] - self.L2 * z2)   # (19)
        Jv = jac(pm, qv1, qv2)
        dqv = solve2(Jv, dxv)                                                       # (10)
        # ----- follower
        x = fk(pf, q1, q2)
        J = jac(pf, q1, q2)
        dx = mv(J, (d1, d2))
        Jd = jacdot(pf, q1, q2, d1, d2)
        L1, L2, Lam = self.L1, self.L2, self.Lam
        e = (x[0] - xv[0], x[1] - xv[1])                                            # (21)
        de = (dx[0] - dxv[0], dx[1] - dxv[1])
        ydv = (dxv[0] - Lam * e[0], dxv[1] - Lam * e[1])                            # (22)
        yddp = tuple((L1 * L1 - L2) * ev[i] + L1 * L2 * (z1, z2)[i] - Lam * de[i] for i in range(2))  # (24)
        s = (de[0] + Lam * e[0], de[1] + Lam * e[1])                                # (26)
        M = mass(pf, q2); C = cor(pf, q2, d1, d2); g = grav(pf, q1, q2); F = pf["F"]; Fc = self.Fc
        qy = solve2(J, ydv)                       # J^-1 ydot_v
        jdqy = mv(Jd, qy)
        w = solve2(J, (yddp[0] - jdqy[0], yddp[1] - jdqy[1]))
        Mw = mv(M, w); Cqy = mv(C, qy)
        fb = mtv(J, (self.Kd * s[0] + self.Kp * e[0], self.Kd * s[1] + self.Kp * e[1]))
        tau = tuple(Mw[i] + Cqy[i] + Fc[i] * qy[i] + g[i] - fb[i] for i in range(2))   # J^T (28)
        Cd = mv(C, (d1, d2))
        rhs = tuple(tau[i] - Cd[i] - F[i] * (d1, d2)[i] - g[i] for i in range(2))
        qdd = solve2(M, rhs)
        dy = (dm1, dm2, qddm[0], qddm[1], dqv[0], dqv[1], ev[0], ev[1], d1, d2, qdd[0], qdd[1])
        extras = dict(xm=xm, dxm=dxm, xv=xv, dxv=dxv, x=x, dx=dx, xd=xd, xdd=xdd, xddd=xddd,
                      sins=(math.sin(qm2), math.sin(qv2), math.sin(q2)))
        return dy, tau_m, tau, extras

    def rhs(self, t, y):
        return self.evaluate(t, y)[0]


def scenario(name):
    if name == "paper":
        L, Fo = arm_params(1.0, "voltage"), arm_params(1.2, "voltage"); Fc = Fo["F"]
    elif name == "paper-torque-drive":
        L, Fo = arm_params(1.0, "torque"), arm_params(1.2, "torque"); Fc = Fo["F"]
    elif name == "paper-approx-model":
        L, Fo = arm_params(1.0, "voltage"), arm_params(1.2, "voltage"); Fc = (0.0, 0.0)
    else:
        raise ValueError(name)
    return Loop(L, Fo, Fc, Path())


def simulate(loop, method="Radau", rtol=1e-10, atol=1e-12, T=30.0, dt_ms=1):
    qm0 = ik(loop.pm, 0.7, 0.2); qv0 = ik(loop.pm, 0.9, 0.0); q0 = ik(loop.pf, 0.5, 0.5)
    y0 = np.array([*qm0, 0, 0, *qv0, 0, 0, *q0, 0, 0], float)
    breaks = [0.0, 5.0, 20.0, 25.0, T]
    kmax = int(round(T * 1000 / dt_ms))
    ks = np.arange(kmax + 1)
    tt = ks * dt_ms / 1000.0
    Y = np.empty((kmax + 1, 12))

    def sing_event(arm):
        idx = {0: 1, 1: 5, 2: 9}[arm]
        f = lambda t, y: abs(math.sin(y[idx])) - 1e-3
        f.terminal = True; f.direction = -1
        return f
    events = [sing_event(i) for i in range(3)]
    nfev = 0; status = "ok"; failure = None; t_end = T
    for a, b in zip(breaks[:-1], breaks[1:]):
        sel = (tt >= a - 1e-12) & (tt <= b + 1e-12)
        sol = solve_ivp(loop.rhs, (a, b), y0, method=method, rtol=rtol, atol=atol,
                        t_eval=tt[sel], events=events)
        nfev += sol.nfev
        Y[np.flatnonzero(sel)[:sol.y.shape[1]]] = sol.y.T
        if sol.status != 0:
            n_ok = np.flatnonzero(sel)[0] + sol.y.shape[1]
            tt, Y = tt[:n_ok], Y[:n_ok]
            t_end = float(tt[-1])
            if sol.status == 1:
                arm = [i for i, ev in enumerate(sol.t_events) if len(ev)][0]
                status = "singular"
                t_end = float(sol.t_events[arm][0])
                failure = {"arm": ["leader", "virtual", "follower"][arm],
                           "t_s": float(sol.t_events[arm][0]), "reason": "|sin q2| < 1e-3"}
            else:
                status = "diverged"
                failure = {"arm": "follower", "t_s": float(sol.t[-1]), "reason": sol.message}
            break
        y0 = sol.y[:, -1]
    return tt, Y, dict(status=status, failure=failure, t_end=t_end, nfev=nfev)


def postprocess(loop, tt, Y):
    n = len(tt)
    out = {k: np.empty((n, 2)) for k in ["x_m", "dx_m", "x_v", "dx_v", "x", "dx", "tau_m", "tau", "x_d", "dx_d", "ddx_d", "ddx_m"]}
    for k in range(n):
        dy, tau_m, tau, ex = loop.evaluate(tt[k], Y[k])
        out["x_m"][k] = ex["xm"]; out["dx_m"][k] = ex["dxm"]; out["x_v"][k] = ex["xv"]
        out["dx_v"][k] = ex["dxv"]; out["x"][k] = ex["x"]; out["dx"][k] = ex["dx"]
        out["tau_m"][k] = tau_m; out["tau"][k] = tau
        out["x_d"][k] = ex["xd"]; out["dx_d"][k] = ex["xdd"]; out["ddx_d"][k] = ex["xddd"]
        pm = loop.pm
        J = jac(pm, Y[k, 0], Y[k, 1]); Jd = jacdot(pm, Y[k, 0], Y[k, 1], Y[k, 2], Y[k, 3])
        a = mv(J, (dy[2], dy[3])); b = mv(Jd, (Y[k, 2], Y[k, 3]))
        out["ddx_m"][k] = (a[0] + b[0], a[1] + b[1])
    out["q_m"] = Y[:, 0:2].copy(); out["dq_m"] = Y[:, 2:4].copy(); out["q_v"] = Y[:, 4:6].copy()
    out["z"] = Y[:, 6:8].copy(); out["q"] = Y[:, 8:10].copy(); out["dq"] = Y[:, 10:12].copy()
    out["t"] = tt
    return out


def metrics(name, out, info, wall):
    t = out["t"]; n = len(t)
    k = np.rint(t * 1000).astype(int)
    win = (k >= 5000) & (k <= 25000)
    pairs = {"sync": ("x", "x_m"), "estimate": ("x_v", "x_m"), "coordination": ("x", "x_v")}
    errs = {}
    for nm, (a, b) in pairs.items():
        errs[nm] = {}
        for kind, pre in (("position", ""), ("velocity", "d")):
            en = np.linalg.norm(out[pre + a] - out[pre + b], axis=1)
            w = en[win]
            i25 = np.flatnonzero(k == 25000)
            errs[nm][kind] = {"peak": float(w.max()) if w.size else None,
                              "rms": float(np.sqrt(np.mean(w ** 2))) if w.size else None,
                              "at_25": float(en[i25[0]]) if i25.size else None,
                              "at_end": float(en[-1])}
    en = np.linalg.norm(out["x"] - out["x_m"], axis=1)
    st = {}
    for lbl, thr in (("1cm", 1e-2), ("1mm", 1e-3)):
        above = np.flatnonzero(~(en < thr))
        if above.size == 0: st[lbl] = float(t[0])
        elif above[-1] == n - 1: st[lbl] = None
        else: st[lbl] = float(t[above[-1] + 1])
    return {"scenario": name, "status": info["status"], "t_end_s": float(info["t_end"]),
            "failure": info["failure"], "window_s": [5.0, 25.0], "errors": errs,
            "settling_time_s": st,
            "max_abs_joint_torque_Nm": {"leader": [float(v) for v in np.abs(out["tau_m"]).max(axis=0)],
                                        "follower": [float(v) for v in np.abs(out["tau"]).max(axis=0)]},
            "wall_time_s": float(wall)}
