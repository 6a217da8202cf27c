"""Gain design from Theorems 1-2, theorem balls, Lyapunov functions along runs, gain sweeps."""

from __future__ import annotations

import math

import numpy as np
import pytest

import armsync
from armsync.analysis.lyapunov import lyapunov_along
from armsync.analysis.theory import (
    GainDesignError,
    design_follower_gains,
    design_virtual_gains,
    follower_ball_radius,
    jacobian_bound,
    require_definite_Vv,
    virtual_ball_radius,
)
from armsync.config import Scenario
from armsync.models import Planar2
from armsync.results.result import Result
from armsync.studies.gain_sweep import fitted_slopes, gain_sweep, scaled_scenario
from tests.conftest import with_sim
from tests.oracle import joint_space_reference as oracle

#: Analytic Lyapunov derivatives against 1 ms central differences (second order, the
#: signals' third derivatives are O(1)): measured 1e-6 relative on the paper run.
LYAPUNOV_RTOL = 1e-4
SQRT5 = math.sqrt(5.0)


def test_virtual_design_formulas_hand_computed() -> None:
    p = design_virtual_gains(1.0, 0.1, 1.0, variant="paper")
    assert p.L1_m == pytest.approx(3 + 3 * 1 / 0.1)  # (16): 33
    assert p.L2_m == pytest.approx(2 + 0.75 + 1.25 * 1.5 * 1 / 0.1)  # (17): 21.5
    c = design_virtual_gains(1.0, 0.1, 2.0, variant="corrected", J_M=SQRT5)
    assert c.L1_m == pytest.approx(3 + 30 * SQRT5)
    assert c.L2_m == pytest.approx(2 + 3.0 + 2.0 * 3 * SQRT5 / 0.1)


def test_follower_design_formulas_hand_computed() -> None:
    p = design_follower_gains(0.01, Lambda_m=0.1, L1_M=1.0, M_M=100.0, F_m=0.5,
                              variant="paper")
    assert p.c == pytest.approx(100 * 1 / (2 * 0.01))  # 5000
    assert p.K_d_m == pytest.approx(1 - 0.5 + 5000) and p.K_p_m == pytest.approx(5001 / 0.1)
    c = design_follower_gains(0.01, Lambda_m=0.1, L1_M=1.0, M_M=100.0, F_m=3.0,
                              variant="corrected", V_M=1.0, J_M=2.0)
    assert c.c == pytest.approx(100 * 1 * 2 * 1 / 0.01)  # 20000
    assert c.K_d_m == pytest.approx(1 - 3 + 20000)  # friction credited
    big_f = design_follower_gains(0.01, Lambda_m=0.1, L1_M=1.0, M_M=1.0, F_m=500.0,
                                  variant="paper")
    assert big_f.K_d_m == 0.0  # friction alone covers (31): any positive K_d
    assert c.K_p_m == pytest.approx(200010)


def test_jacobian_bound_is_computed() -> None:
    assert jacobian_bound(Planar2()) == pytest.approx(SQRT5, rel=1e-12)
    assert jacobian_bound(Planar2(a1=1.2, a2=1.2)) == pytest.approx(1.2 * SQRT5, rel=1e-12)


def test_corrected_design_meets_its_ball_and_the_printed_17_does_not() -> None:
    for ell in (1.0, 2.0):
        d = design_virtual_gains(0.7, 0.05, ell, variant="corrected", J_M=SQRT5)
        L1, L2 = np.diag([d.L1_m, ell * d.L1_m]), np.diag([d.L2_m, ell * d.L2_m])
        r = virtual_ball_radius(L1, L2, 0.7, variant="corrected", J_M=SQRT5)
        assert r is not None and r <= 0.05 * (1 + 1e-9)
    p = design_virtual_gains(0.7, 0.05, 1.0, variant="paper")
    r = virtual_ball_radius(p.L1_m * np.eye(2), p.L2_m * np.eye(2), 0.7, variant="paper")
    assert r is not None and r > 1.5 * 0.05  # (17)'s last term is half of what (15) needs


def test_paper_gains_are_below_what_theorem_1_covers() -> None:
    assert virtual_ball_radius(np.eye(2), np.eye(2), 0.7, variant="paper") is None
    r_e = follower_ball_radius(700 * np.eye(2), 450 * np.eye(2), 0.1 * np.eye(2), np.eye(2),
                               M_M=2500.0, F_m=2700.0, variant="paper")
    assert r_e == pytest.approx(0.5 * 2500.0 / (0.1 * 700 - 1))


def test_design_rejects_bad_requests() -> None:
    with pytest.raises(GainDesignError, match="L2"):
        require_definite_Vv(0.2 * np.eye(2))
    with pytest.raises(GainDesignError, match="delta_v"):
        design_virtual_gains(1.0, 0.0)
    with pytest.raises(GainDesignError, match="ell"):
        design_virtual_gains(1.0, 0.1, 0.5, J_M=2.0)
    with pytest.raises(GainDesignError, match="J_M"):
        design_virtual_gains(1.0, 0.1, variant="corrected")
    with pytest.raises(GainDesignError, match="L2"):
        virtual_ball_radius(np.eye(2), 0.25 * np.eye(2), 1.0, variant="paper")


def _check_lyapunov(r: Result) -> None:
    L = lyapunov_along(r)
    late = r.t >= 1.0
    if r.failure is not None:  # the blow-up next to a singularity is not resolved at 1 ms
        late &= r.t <= r.failure.t_s - 0.5
    for a, b in ((L.dV_v, L.dV_v_numeric), (L.dV_e, L.dV_e_numeric), (L.dV, L.dV_numeric)):
        assert np.max(np.abs(a[late] - b[late])) < LYAPUNOV_RTOL * np.max(np.abs(a[late]))
    assert np.all(L.V_v > 0) and np.all(L.V_e > 0)


def test_lyapunov_derivatives_match_numerical_on_the_paper_run(
        paper_continuous: Result) -> None:
    _check_lyapunov(paper_continuous)


def test_lyapunov_derivatives_with_friction_model_zero(approx_model: Result) -> None:
    _check_lyapunov(approx_model)


@pytest.mark.parametrize("law", ["virtual-ff", "oracle-ff"])
def test_lyapunov_derivatives_with_feed_forward(paper: Scenario, law: str) -> None:
    import dataclasses

    sc = dataclasses.replace(paper, follower_control=dataclasses.replace(
        paper.follower_control, law=law))
    _check_lyapunov(armsync.simulate(with_sim(sc, t_end=6.0)))


def test_design_rule_is_anchored_at_the_paper_gains(paper: Scenario) -> None:
    one = scaled_scenario(paper, 1.0, "design")
    assert np.array_equal(one.follower_control.K_p, paper.follower_control.K_p)
    assert np.array_equal(one.follower_control.K_d, paper.follower_control.K_d)
    two = scaled_scenario(paper, 2.0, "design")
    assert two.follower_control.K_p[0, 0] == pytest.approx((1 + 69 * 2) / 0.1)
    assert two.follower_control.K_d[0, 0] == pytest.approx(900.0)  # F_m > 1 on the path
    assert np.array_equal(two.virtual.L1, 2 * np.eye(2))
    with pytest.raises(ValueError, match="k:"):
        scaled_scenario(paper, -1.0, "fixed")


def test_virtual_bound_falls_as_one_over_k(paper: Scenario) -> None:
    short = with_sim(paper, t_end=25.0)
    rows = gain_sweep(short, (1.0, 2.0, 5.0), ("fixed",), workers=2)
    est = [r["bound_estimate_m"] for r in rows]
    assert all(r["status"] == "ok" for r in rows)
    assert est[0] > est[1] > est[2]
    slope = fitted_slopes(rows, "bound_estimate_m")["fixed"]
    assert slope is not None and -1.3 < slope < -0.8
    # the k = 5 point against the independent oracle
    loop = oracle.scenario("paper")
    loop.L1 = loop.L2 = 5.0
    tt, Y, _ = oracle.simulate(loop)  # to 30 s; compared over [10, 25] s
    out = oracle.postprocess(loop, tt, Y)
    w = (tt >= 10.0) & (tt <= 25.0)
    ref = float(np.max(np.linalg.norm(out["x_v"][w] - out["x_m"][w], axis=1)))
    assert rows[2]["bound_estimate_m"] == pytest.approx(ref, rel=1e-6)
    ref_sync = float(np.max(np.linalg.norm(out["x"][w] - out["x_m"][w], axis=1)))
    assert rows[2]["bound_sync_m"] == pytest.approx(ref_sync, rel=1e-6)
