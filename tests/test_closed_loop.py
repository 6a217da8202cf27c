"""Closed-loop runs of the paper scenario: values checked against derivations and an oracle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm

import armsync
from armsync.analysis.bounds import (
    GRID_PER_S,
    H_HORIZON_TIME_CONSTANTS,
    impulse_response_l1,
    predict_virtual_error,
    virtual_error_bound,
)
from armsync.analysis.metrics import compute_metrics
from armsync.config import Scenario
from armsync.models.opspace import opspace_terms
from armsync.results.result import Result
from tests.conftest import with_sim
from tests.oracle import joint_space_reference as oracle

#: The continuous loop is integrated at rtol 1e-10, atol 1e-12; states of size ~1 are
#: therefore good to ~1e-10. Identities that hold exactly in continuous time are checked
#: to 100x that.
CONTINUOUS_ATOL = 1e-8
#: Continuous vs 1 kHz sampled: the sampled loop is first order in the period T (ZOH and
#: forward Euler); at T = 1 ms the measured gap is 2.7e-4 m in positions, 3.3e-3 m/s in
#: velocities (leader's fast transient at t < 10 ms) and 0.2 % of the peak torque.
SAMPLED_POS_TOL = 1e-3
SAMPLED_VEL_TOL = 1e-2
SAMPLED_TORQUE_RTOL = 1e-2
#: Relative agreement of metrics with the independent oracle (both at rtol 1e-10).
ORACLE_RTOL = 1e-6
#: z - z(0) against the trapezoidal integral of the recorded e_v (11) at h = 1 ms: the
#: rule's error h^2/12 int |e_v''| dt; measured 5.2e-8.
Z_INTEGRAL_ATOL = 2e-7
#: The paper run's errors at its end [m]: measured |x - x_m| 2.36e-3, |x_v - x_m| 5.84e-4
#: (deterministic to ~1e-8, the integrator's tolerance); a factor 2 either way.
SYNC_AT_END_M = (1.2e-3, 4.7e-3)
ESTIMATE_AT_END_M = (2.9e-4, 1.2e-3)


def leader_error_analytic(sc: Scenario, t: np.ndarray) -> np.ndarray:
    """x_d - x_m for e'' + K_d e' + K_p e = 0 with scalar gains, e(0) = x_d(0) - x_m(0)."""
    kp, kd = sc.leader_control.K_p[0, 0], sc.leader_control.K_d[0, 0]
    r1, r2 = np.roots([1.0, kd, kp])
    e0 = np.subtract(sc.path.x_start, sc.initial.x_m)
    a, b = -r2 * e0 / (r1 - r2), r1 * e0 / (r1 - r2)  # de(0) = 0
    return np.outer(np.exp(r1 * t), a) + np.outer(np.exp(r2 * t), b)


def test_leader_tracking_error_is_the_linear_closed_loop(paper: Scenario,
                                                        paper_continuous: Result) -> None:
    r = paper_continuous
    err = r["x_d"] - r["x_m"]
    assert np.max(np.abs(err - leader_error_analytic(paper, r.t))) < CONTINUOUS_ATOL


def test_virtual_error_equals_its_linear_prediction(paper: Scenario,
                                                    paper_continuous: Result) -> None:
    """(11)-(12) with the leader's linear tracking error: e_v from gains and path alone."""
    r = paper_continuous
    assert np.max(np.abs(r["e_v"] - predict_virtual_error(paper, r.t))) < CONTINUOUS_ATOL



def test_recorded_positions_are_the_kinematics_of_the_recorded_joints(
        paper: Scenario, paper_continuous: Result, paper_sampled: Result) -> None:
    """Every engine records x_m, x_v, x from the laws: they must be d(q) of q_m, q_v, q.

    And e_v is (8) of the recorded joints, d_m(q_v) - d_m(q_m), whose integral is the
    recorded z (11): exactly forward Euler's in the sampled loop.
    """
    r = paper_continuous
    for x_name, q_name, arm in (("x_m", "q_m", paper.leader), ("x_v", "q_v", paper.leader),
                                ("x", "q", paper.follower)):
        fk = np.array([arm.fk(q) for q in r[q_name][::50]])
        assert np.max(np.abs(fk - r[x_name][::50])) < 1e-14, x_name
    for run in (r, paper_sampled):
        e_v = np.array([paper.leader.fk(q_v) - paper.leader.fk(q_m)  # (8)
                        for q_v, q_m in zip(run["q_v"][::50], run["q_m"][::50], strict=True)])
        assert np.max(np.abs(e_v - run["e_v"][::50])) < 1e-14
    trapezoids = np.diff(r.t)[:, None] * (r["e_v"][1:] + r["e_v"][:-1]) / 2
    integral = np.cumsum(trapezoids, axis=0)  # of dz = e_v (11), by the trapezoidal rule
    assert np.max(np.abs(r["z"][1:] - r["z"][0] - integral)) < Z_INTEGRAL_ATOL
    s = paper_sampled  # z_{k+1} = z_k + T e_v,k (11)
    T = s.scenario.simulation.dt
    assert np.max(np.abs(np.diff(s["z"], axis=0) - T * s["e_v"][:-1])) < 1e-15


def test_virtual_error_stays_inside_the_derived_bound(paper: Scenario,
                                                      paper_continuous: Result) -> None:
    r = paper_continuous
    window = (r.t >= 10.0) & (r.t <= 25.0)
    sup = float(np.max(np.linalg.norm(r["e_v"][window], axis=1)))
    bound = virtual_error_bound(paper, 10.0, 25.0)
    assert sup <= bound.total
    assert bound.total < 2.0 * sup  # and the bound is not vacuous (measured 1.64x)
    # ||h||_1 for s^2 + s + 1 (zeta = 1/2, omega = 1): 2/sqrt(3) * int e^{-t/2}|sin(sqrt3 t/2)|
    t = np.linspace(0, 80, 800_001)
    h = 2 / np.sqrt(3) * np.exp(-t / 2) * np.abs(np.sin(np.sqrt(3) * t / 2))
    assert bound.h_l1 == pytest.approx(np.trapezoid(h, t), rel=1e-6)


def _h_l1_one_step_at_a_time(L1: np.ndarray, L2: np.ndarray) -> float:
    """``||h||_1`` as first written: one step of ``expm(Av dt)`` and one SVD per sample."""
    n = L1.shape[0]
    Av = np.block([[np.zeros((n, n)), np.eye(n)], [-L2, -L1]])
    slowest = 1.0 / float(np.min(-np.real(np.linalg.eigvals(Av))))
    dt = min(1.0 / GRID_PER_S, slowest / 100.0)
    step, X = expm(Av * dt), np.vstack([np.zeros((n, n)), np.eye(n)])
    norms = []
    for _ in range(int(H_HORIZON_TIME_CONSTANTS * slowest / dt) + 1):
        norms.append(np.linalg.norm(X[:n], 2))
        X = step @ X
    return float(np.trapezoid(norms, dx=dt))


@pytest.mark.parametrize(("L1", "L2"), [
    (20.0 * np.eye(2), 100.0 * np.eye(2)),  # critical damping: Av is defective
    (np.array([[20.0, 3.0], [3.0, 18.0]]), np.array([[100.0, 10.0], [10.0, 90.0]])),  # coupled
])
def test_impulse_response_l1_equals_the_step_by_step_sum(paper: Scenario, L1: np.ndarray,
                                                         L2: np.ndarray) -> None:
    """The batched powers and SVDs give the sum of the loop (6001 samples here)."""
    sc = dataclasses.replace(paper, virtual=dataclasses.replace(paper.virtual, L1=L1, L2=L2))
    ref = _h_l1_one_step_at_a_time(L1, L2)
    assert impulse_response_l1(sc) == pytest.approx(ref, rel=1e-12, abs=0)  # measured 1e-14
    assert ref == pytest.approx(0.01, rel=0.3)  # critical: int t e^(-10 t) dt = 1/100 exactly


def test_follower_closed_loop_satisfies_27_28(paper: Scenario, paper_continuous: Result) -> None:
    """M_x ds + (C_x + F_x + K_d) s + K_p e = -M_x L1 dx_m (the unknown part of (25))."""
    r, fol = paper_continuous, paper.follower
    ds = np.gradient(r["s"], r.t, axis=0)  # second-order central differences, h = 1 ms
    worst = 0.0
    for k in range(2000, r.t.size - 1, 997):
        op = opspace_terms(fol, r["q"][k], r["dq"][k])
        g = paper.follower_control
        lhs = op.M_x @ ds[k] + (op.C_x + op.F_x + g.K_d) @ r["s"][k] + g.K_p @ r["e"][k]
        rhs = -op.M_x @ paper.virtual.L1 @ r["dx_m"][k]
        scale = np.max(np.abs(op.M_x @ ds[k])) + np.max(np.abs(g.K_d @ r["s"][k])) + 1.0
        worst = max(worst, float(np.max(np.abs(lhs - rhs)) / scale))
    assert worst < 1e-4  # central-difference error of ds at 1 ms, relative


def test_paper_run_values(paper_continuous: Result) -> None:
    m = compute_metrics(paper_continuous)
    assert m["status"] == "ok" and m["failure"] is None and m["t_end_s"] == 30.0
    assert paper_continuous.t.size == 30001
    sync, est = m["errors"]["sync"]["position"], m["errors"]["estimate"]["position"]
    # errors are "practically" stable: small but non-zero at the end
    assert SYNC_AT_END_M[0] < sync["at_end"] < SYNC_AT_END_M[1], sync
    assert ESTIMATE_AT_END_M[0] < est["at_end"] < ESTIMATE_AT_END_M[1], est
    assert m["settling_time_s"]["1cm"] is not None and m["settling_time_s"]["1cm"] < 25.0
    assert est["peak"] <= sync["peak"]


def test_metrics_agree_with_the_independent_oracle(paper_continuous: Result) -> None:
    loop = oracle.scenario("paper")
    tt, Y, info = oracle.simulate(loop)
    ref = oracle.metrics("paper", oracle.postprocess(loop, tt, Y), info, 0.0)
    mine = compute_metrics(paper_continuous)
    for name, kinds in ref["errors"].items():
        for kind, stats in kinds.items():
            for stat, value in stats.items():
                assert mine["errors"][name][kind][stat] == pytest.approx(value, rel=ORACLE_RTOL), \
                    (name, kind, stat)
    assert mine["settling_time_s"] == ref["settling_time_s"]
    for arm in ("leader", "follower"):
        assert mine["max_abs_joint_torque_Nm"][arm] == pytest.approx(
            ref["max_abs_joint_torque_Nm"][arm], rel=ORACLE_RTOL)


def test_continuous_and_sampled_runs_agree(paper_continuous: Result,
                                           paper_sampled: Result) -> None:
    c, s = paper_continuous, paper_sampled
    assert s.status == "ok" and np.array_equal(c.t, s.t)
    for key in ("x", "x_m", "x_v"):
        assert np.max(np.linalg.norm(c[key] - s[key], axis=1)) < SAMPLED_POS_TOL, key
    for key in ("dx", "dx_m", "dx_v"):
        assert np.max(np.linalg.norm(c[key] - s[key], axis=1)) < SAMPLED_VEL_TOL, key
    for key in ("tau", "tau_m"):
        assert np.max(np.abs(c[key] - s[key])) < SAMPLED_TORQUE_RTOL * np.max(np.abs(c[key]))


def test_sampled_loop_converges_at_first_order(paper: Scenario) -> None:
    short = with_sim(paper, t_end=3.0)
    c = armsync.simulate(short)
    gaps = []
    for rate in (500.0, 1000.0):
        s = armsync.simulate(with_sim(short, mode="sampled", sample_rate_hz=rate))
        step = int(rate / 1000.0) if rate >= 1000 else 1
        ref = c["x_v"][:: int(1000.0 / rate)] if rate < 1000 else c["x_v"]
        gaps.append(float(np.max(np.linalg.norm(ref - s["x_v"][::step], axis=1))))
    assert 1.6 < gaps[0] / gaps[1] < 2.4  # halving T halves the gap


def test_shorter_horizon_gives_the_same_trajectory(paper: Scenario,
                                                   paper_continuous: Result) -> None:
    """Stopping at 2 s changes the integrator's steps, not the solution (within tolerance).

    Bit-for-bit determinism of a repeated run is checked for every scenario in
    test_scenarios.py.
    """
    again = armsync.simulate(with_sim(paper, t_end=2.0))
    n = again.t.size
    for key in ("x_m", "x_v", "x", "q_m", "q_v", "q"):
        assert np.max(np.abs(again[key] - paper_continuous[key][:n])) < CONTINUOUS_ATOL, key


def test_approximate_model_reaches_a_singularity(approx_model: Result) -> None:
    """F(x) = 0 in the follower law: the follower lags and folds its elbow (see README)."""
    r = approx_model
    assert r.status == "singular" and r.failure is not None
    assert r.failure.arm == "follower"
    assert 10.0 < r.failure.t_s < 20.0
    assert r.t[-1] <= r.failure.t_s < r.t[-1] + 1e-3  # data kept up to the stop
    assert abs(np.sin(r["q"][-1, 1])) < 2e-3
    m = compute_metrics(r)
    assert m["status"] == "singular" and m["t_end_s"] == r.failure.t_s
    assert m["errors"]["sync"]["position"]["at_25"] is None
    loop = oracle.scenario("paper-approx-model")
    _, _, info = oracle.simulate(loop)
    assert info["failure"]["arm"] == "follower"
    assert r.failure.t_s == pytest.approx(info["failure"]["t_s"], rel=ORACLE_RTOL)


def test_leader_through_its_singularity_stops_with_the_arm_named(paper: Scenario) -> None:
    """A leader started opposite the path's start moves straight through the base (q2 = pi)."""
    sc = dataclasses.replace(paper, initial=dataclasses.replace(paper.initial,
                                                                x_m=(-0.2, -0.2)))
    r = armsync.simulate(with_sim(sc, t_end=3.0))
    assert r.status == "singular" and r.failure is not None
    assert r.failure.arm == "leader" and 0.0 < r.failure.t_s < 3.0
    assert r.t.size > 1 and np.all(np.isfinite(r["x_m"]))
    assert abs(np.sin(r["q_m"][-1, 1])) < 0.01


def test_sampled_approximate_model_stops_like_the_continuous_one(approx_model: Result) -> None:
    """The sampled loop checks the arms at the samples and finds the same singularity."""
    assert approx_model.failure is not None
    sc = with_sim(approx_model.scenario, mode="sampled")
    r = armsync.simulate(sc)
    assert r.status == "singular" and r.failure is not None and r.failure.arm == "follower"
    assert r.failure.t_s == pytest.approx(approx_model.failure.t_s, abs=0.1)
