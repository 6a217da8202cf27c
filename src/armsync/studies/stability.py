"""The ``stability.json`` report: designed gains, theorem balls, Lyapunov checks, bounds."""

from __future__ import annotations

from typing import Any

import numpy as np

from armsync.analysis.lyapunov import LyapunovSeries, lyapunov_along
from armsync.analysis.theory import (
    VARIANTS,
    design_follower_gains,
    design_virtual_gains,
    follower_ball_radius,
    jacobian_bound,
    opspace_bounds_on_path,
    virtual_ball_radius,
)
from armsync.results.result import Result
from armsync.studies.gain_sweep import BOUND_WINDOW

#: Derivative checks start here, after the leader's fast transient (pole near -149 1/s)
#: that 1 ms central differences cannot resolve [s].
DERIVATIVE_CHECK_FROM_S = 1.0


def _fraction(mask: np.ndarray, where: np.ndarray) -> float | None:
    return float(np.mean(mask[where])) if np.any(where) else None


def stability_report(result: Result, *, delta_v: float, delta_e: float, ell: float = 1.0,
                     V_M: float | None = None) -> tuple[dict[str, Any], LyapunovSeries]:
    """Everything ``armsync theory`` writes, and the Lyapunov series it plots.

    ``V_M`` defaults to the run's own ``sup ||dq_m||`` (empirical; the theorem asks for an
    a-priori bound).
    """
    sc = result.scenario
    V_M_used = float(np.max(np.linalg.norm(result["dq_m"], axis=1))) if V_M is None else V_M
    J_M = jacobian_bound(sc.leader)
    region = opspace_bounds_on_path(sc.follower, sc.path)
    L1, L2 = sc.virtual.L1, sc.virtual.L2
    lam_m = float(np.min(np.linalg.eigvalsh(sc.follower_control.Lambda)))
    fc = sc.follower_control
    series = lyapunov_along(result)
    t = series.t
    late = t >= DERIVATIVE_CHECK_FROM_S
    window = (t >= BOUND_WINDOW[0]) & (t <= BOUND_WINDOW[1])

    designs: dict[str, Any] = {}
    balls: dict[str, Any] = {}
    for variant in VARIANTS:
        vd = design_virtual_gains(V_M_used, delta_v, ell, variant=variant, J_M=J_M)
        fd = design_follower_gains(delta_e, Lambda_m=lam_m, L1_M=vd.L1_m * ell,
                                   M_M=region.M_M, F_m=region.F_m, variant=variant,
                                   V_M=V_M_used, J_M=J_M)
        designs[variant] = {"L1_m": vd.L1_m, "L2_m": vd.L2_m, "K_p_m": fd.K_p_m,
                            "K_d_m": fd.K_d_m, "ball_of_designed_L_from_15":
                            virtual_ball_radius(vd.L1_m * np.eye(2), vd.L2_m * np.eye(2),
                                                V_M_used, variant=variant, J_M=J_M)}
        r_v = virtual_ball_radius(L1, L2, V_M_used, variant=variant, J_M=J_M)
        r_e = follower_ball_radius(fc.K_p, fc.K_d, fc.Lambda, L1, M_M=region.M_M,
                                   F_m=region.F_m, variant=variant, V_M=V_M_used, J_M=J_M)
        outside_v = series.norm_ev_z >= r_v if r_v is not None else np.zeros(t.size, bool)
        outside_e = series.norm_e_s >= r_e if r_e is not None else np.zeros(t.size, bool)
        balls[variant] = {
            "delta_v": r_v, "delta_e": r_e,
            "samples_outside_delta_v": int(np.sum(outside_v)),
            "samples_outside_delta_e": int(np.sum(outside_e)),
            "fraction_dVv_positive_outside_delta_v":
                _fraction(series.dV_v > 0, outside_v) if r_v is not None else None,
            "fraction_dVe_positive_outside_delta_e":
                _fraction(series.dV_e > 0, outside_e) if r_e is not None else None,
            "fraction_dV_positive_outside_both":
                _fraction(series.dV > 0, outside_v & outside_e)
                if r_v is not None and r_e is not None else None,
        }

    def mismatch(a: np.ndarray, b: np.ndarray) -> float | None:
        if not np.any(late):
            return None
        return float(np.max(np.abs(a[late] - b[late])) / max(np.max(np.abs(a[late])), 1e-300))

    report = {
        "scenario": sc.name, "mode": sc.simulation.mode, "follower_law": fc.law,
        "inputs": {"delta_v": delta_v, "delta_e": delta_e, "ell": ell, "V_M": V_M_used,
                   "V_M_source": "given" if V_M is not None else "sup ||dq_m|| of this run"},
        "leader_jacobian_bound_J_M": J_M,
        "follower_region": {"M_M": region.M_M, "M_m": region.M_m, "F_m": region.F_m,
                            "min_singularity_measure": region.min_singularity_measure},
        "designed_gains": designs,
        "scenario_gains_balls": balls,
        "lyapunov": {
            "derivative_check_from_s": DERIVATIVE_CHECK_FROM_S,
            "dVv_eq14_vs_numeric_max_rel": mismatch(series.dV_v, series.dV_v_numeric),
            "dVe_eq30_vs_numeric_max_rel": mismatch(series.dV_e, series.dV_e_numeric),
            "dV_eq35_vs_numeric_max_rel": mismatch(series.dV, series.dV_numeric),
            "fraction_dVv_positive": float(np.mean(series.dV_v > 0)),
            "fraction_dVe_positive": float(np.mean(series.dV_e > 0)),
            "fraction_dV_positive": float(np.mean(series.dV > 0)),
        },
        "empirical_bounds": {
            "window_s": list(BOUND_WINDOW),
            "sup_norm_ev_z": float(np.max(series.norm_ev_z[window])) if window.any() else None,
            "sup_norm_e_s": float(np.max(series.norm_e_s[window])) if window.any() else None,
        },
    }
    return report, series
