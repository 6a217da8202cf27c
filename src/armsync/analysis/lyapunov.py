r"""Lyapunov functions of [1]_ evaluated along a run, with analytic and numerical derivatives.

.. math::
    V_v = \tfrac12 e_v^T e_v + \tfrac12 z^T L_2 z + \tfrac12 z^T e_v \quad (13)

    \dot V_v = -e_v^T(L_1 - \tfrac12 I)e_v - \tfrac12 z^T L_2 z - \tfrac12 z^T L_1 e_v
               - (e_v + \tfrac12 z)^T \dot x_m \quad (14)

    V_e = \tfrac12 s^T M(x) s + \tfrac12 e^T K_p e \quad (29)

    \dot V_e = -s^T(F(x) + K_d)s - e^T K_p \Lambda e - s^T M(x) L_1(\dot x_m - v)
               + s^T(F_c(x) - F(x))\dot y_v \quad (30)

    V = V_e + V_v \quad (32),\qquad \dot V = \dot V_e + \dot V_v \quad (35)

(30) is written for every follower law: ``v`` is the feed-forward velocity (0 for the
paper's law) and ``F_c`` the friction the law uses (``F`` itself, or 0 with
``friction_model = "zero"``); for the paper's law with its model it is (30) exactly.
The analytic derivatives hold for the continuous loop; in sampled mode the torques are
held between samples and they are approximations.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from armsync.models.base import Array
from armsync.opspace import opspace_terms
from armsync.result import Result


class LyapunovSeries(NamedTuple):
    """``V_v, V_e, V`` and their derivatives at the samples of a run."""

    t: Array
    V_v: Array
    dV_v: Array
    dV_v_numeric: Array
    V_e: Array
    dV_e: Array
    dV_e_numeric: Array
    V: Array
    dV: Array
    dV_numeric: Array
    norm_ev_z: Array
    norm_e_s: Array


def _quad(A: Array, u: Array, v: Array) -> Array:
    """Row-wise ``u_k^T A v_k``."""
    return np.einsum("ki,ij,kj->k", u, A, v)


def lyapunov_along(result: Result) -> LyapunovSeries:
    """Evaluate (13), (14), (29), (30), (32), (35) on ``result``'s samples."""
    sc = result.scenario
    L1, L2 = sc.virtual.L1, sc.virtual.L2
    fc = sc.follower_control
    t = result.t
    e_v, z, e, s = result["e_v"], result["z"], result["e"], result["s"]
    dx_m, dx_v = result["dx_m"], result["dx_v"]
    n = e_v.shape[1]
    V_v = 0.5 * np.sum(e_v * e_v, 1) + 0.5 * _quad(L2, z, z) + 0.5 * np.sum(z * e_v, 1)  # (13)
    dV_v = (-_quad(L1 - 0.5 * np.eye(n), e_v, e_v) - 0.5 * _quad(L2, z, z)
            - 0.5 * _quad(L1, z, e_v) - np.sum((e_v + 0.5 * z) * dx_m, 1))  # (14)
    v_ff = (np.zeros_like(dx_m) if fc.law == "paper" else dx_v if fc.law == "virtual-ff"
            else dx_m)
    dy_v = result["dx"] - s  # the reference velocity, from the recorded s of Eq. 26
    V_e = np.empty(t.size)
    dV_e = np.empty(t.size)
    for k in range(t.size):
        op = opspace_terms(sc.follower, result["q"][k], result["dq"][k])
        F_c = op.F_x if fc.friction_model == "model" else np.zeros_like(op.F_x)
        sk, ek = s[k], e[k]
        V_e[k] = 0.5 * sk @ op.M_x @ sk + 0.5 * ek @ fc.K_p @ ek  # (29)
        dV_e[k] = (-sk @ (op.F_x + fc.K_d) @ sk - ek @ fc.K_p @ fc.Lambda @ ek
                   - sk @ op.M_x @ L1 @ (dx_m[k] - v_ff[k])
                   + sk @ (F_c - op.F_x) @ dy_v[k])  # (30)
    V = V_e + V_v  # (32)
    dV = dV_e + dV_v  # (35)
    if t.size > 2:
        numeric = [np.gradient(x, t) for x in (V_v, V_e, V)]
    else:
        numeric = [np.full(t.size, np.nan)] * 3
    return LyapunovSeries(t, V_v, dV_v, numeric[0], V_e, dV_e, numeric[1], V, dV, numeric[2],
                          np.hypot(np.linalg.norm(e_v, axis=1), np.linalg.norm(z, axis=1)),
                          np.hypot(np.linalg.norm(e, axis=1), np.linalg.norm(s, axis=1)))
