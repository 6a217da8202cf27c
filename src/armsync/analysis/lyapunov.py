r"""Lyapunov functions of [1]_ evaluated along a run, with analytic and numerical derivatives.

.. math::
    V_v = \tfrac12 e_v^T e_v + \tfrac12 z^T L_2 z + \tfrac12 z^T e_v \quad (13)

    \dot V_v = -e_v^T(L_1 - \tfrac12 I)e_v - \tfrac12 z^T L_2 z - \tfrac12 z^T L_1 e_v
               - (e_v + \tfrac12 z)^T \dot x_m \quad (14)

    V_e = \tfrac12 s^T M(x) s + \tfrac12 e^T K_p e \quad (29)

    \dot V_e = -s^T(F(x) + K_d)s - e^T K_p \Lambda e - s^T M(x) L_1(\dot x_m - v)
               + s^T(F_c(x) - F(x))\dot y_v \quad (30)

    V = V_e + V_v \quad (32),\qquad \dot V = \dot V_e + \dot V_v \quad (35)

(30) is written for every follower law and every controller model: ``v`` is the
feed-forward velocity (0 for the paper's law), and the last term of (30) becomes
``s_q^T (tau - tau^*)`` with ``s_q = J^{-1} s`` and ``tau^*`` the law's torque with the
plant's own model (the regressor of the arm times the plant's parameters, at the joint
reference of the reference that :func:`~armsync.control.sync.reference_law` forms from the
record): every model error, and the ``F_c - F`` of ``friction_model = "zero"``, is in
it; for the paper's law with an exact model it is (30) exactly. The adaptive law adds
``V_theta = 1/2 theta~^T Gamma^-1 theta~`` over its adapted parameters,
``theta~ = theta^ - theta_plant``, with ``dV_theta = theta~^T Gamma^-1 dtheta^`` from (A2)
without the projection (docs/theory.md), and ``V = V_e + V_v + V_theta``.
With a ``[mapping]`` ``y = A x + o`` the follower's terms of (30) are in its own space:
``L_1 (dx_m - v)`` enters as ``A L_1 (dx_m - v)``.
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

from armsync.config.control import FEEDFORWARD
from armsync.control.adaptive import adaptation_rate, adaptive_torque, joint_reference
from armsync.control.follower import reference_acceleration
from armsync.control.params import dynamic_parameters, follower_params
from armsync.control.sync import reference_law
from armsync.models.base import Array, arm_regressor
from armsync.models.opspace import opspace_terms
from armsync.results.result import Result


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
    V_theta: Array | None = None
    dV_theta: Array | None = None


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
    ff = fc.law if fc.law != "adaptive" else FEEDFORWARD[fc.adaptation.feedforward]
    v_ff = (np.zeros_like(dx_m) if ff == "paper" else dx_v if ff == "virtual-ff" else dx_m)
    P = follower_params(sc)[0]
    theta_plant = dynamic_parameters(sc.follower)[0]
    theta_hat = result.signals.get("theta_hat")
    V_e = np.empty(t.size)
    dV_e = np.empty(t.size)
    dtheta = np.zeros((t.size, theta_plant.size))
    for k in range(t.size):
        q, dq = result["q"][k], result["dq"][k]
        op = opspace_terms(sc.follower, q, dq)
        sk, ek = s[k], e[k]
        # the reference of Eq. 22-24 as the run's law formed it: the law, not a copy of it
        a_ref = reference_acceleration(e_v[k], z[k], dx_v[k], dx_m[k], L1, L2, P["ref_law"])
        dy_v, ddy_v = reference_law(P, result["x_v"][k], dx_v[k], a_ref, result["x"][k],
                                    result["dx"][k], op.J, op.M_x, op.C_x, op.F_x, op.g_x)[3:]
        dq_r, ddq_r = joint_reference(op.J_inv, sc.follower.jacobian_dot(q, dq), dy_v, ddy_v)
        Y, known = arm_regressor(sc.follower, q, dq, dq_r, ddq_r)
        s_q = op.J_inv @ sk
        tau_true = adaptive_torque(Y, known, theta_plant, op.J, fc.K_d, fc.K_p, sk, ek)
        V_e[k] = 0.5 * sk @ op.M_x @ sk + 0.5 * ek @ fc.K_p @ ek  # (29)
        dV_e[k] = (-sk @ (op.F_x + fc.K_d) @ sk - ek @ fc.K_p @ fc.Lambda @ ek
                   - sk @ op.M_x @ P["map_A"] @ L1 @ (dx_m[k] - v_ff[k])
                   + s_q @ (result["tau"][k] - tau_true))  # (30), any model
        if theta_hat is not None:
            dtheta[k] = adaptation_rate(P, theta_hat[k], Y, s_q, sk)
    V_theta = dV_theta = None
    if theta_hat is not None:
        gain = np.diag(P["Gamma"])
        inv = np.where(gain > 0, 1.0 / np.where(gain > 0, gain, 1.0), 0.0)
        err = theta_hat - theta_plant
        V_theta = 0.5 * np.sum(err * err * inv, 1)
        dV_theta = np.sum(err * dtheta * inv, 1)
        V_e, dV_e = V_e + V_theta, dV_e + dV_theta  # the adaptive law's V_e: (29) + V_theta
    V = V_e + V_v  # (32)
    dV = dV_e + dV_v  # (35)
    if t.size > 2:
        numeric = [np.gradient(x, t) for x in (V_v, V_e, V)]
    else:
        numeric = [np.full(t.size, np.nan)] * 3
    return LyapunovSeries(t, V_v, dV_v, numeric[0], V_e, dV_e, numeric[1], V, dV, numeric[2],
                          np.hypot(np.linalg.norm(e_v, axis=1), np.linalg.norm(z, axis=1)),
                          np.hypot(np.linalg.norm(e, axis=1), np.linalg.norm(s, axis=1)),
                          V_theta, dV_theta)
