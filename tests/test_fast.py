"""The compiled (numba) hot path against the numpy one: same equations, same numbers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import armsync
from armsync.config import Scenario
from armsync.live.controller import SyncController
from armsync.results.result import Result
from tests.conftest import with_sim

#: Same arithmetic up to operation order (scalar 2x2 formulas vs LAPACK): differences are
#: round-off, measured 6e-15 in positions and 1e-14 relative in torques over 30 s, 1.2e-15
#: relative in torques over T_SAMPLED.
SAME_RTOL = 1e-12
#: Horizon of the whole sampled paper run compared [s]: the leader's and the follower's
#: transients, where a gain off by 1e-10 moves the torques by 5e-11 relative.
T_SAMPLED = 2.0
#: Continuous mode: the adaptive integrator may take different steps on round-off
#: differences; agreement is then at the integration tolerance (rtol 1e-10).
CONTINUOUS_TOL = 1e-8


def assert_same(a: Result, b: Result, rtol: float) -> None:
    assert a.status == b.status and np.array_equal(a.t, b.t)
    for key in a.signals:
        scale = max(1.0, float(np.max(np.abs(a[key]))))
        assert np.max(np.abs(a[key] - b[key])) <= rtol * scale, key


def backend(sc: Scenario, name: str, **sim: object) -> Result:
    return armsync.simulate(with_sim(sc, backend=name, **sim))


def test_sampled_paper_run_is_identical(paper: Scenario) -> None:
    ref = backend(paper, "numpy", mode="sampled", t_end=T_SAMPLED)
    assert_same(ref, backend(paper, "numba", mode="sampled", t_end=T_SAMPLED), SAME_RTOL)
    # and the comparison sees a compiled path that is off by 1e-10 in one gain
    off = dataclasses.replace(paper, virtual=dataclasses.replace(
        paper.virtual, L1=paper.virtual.L1 * (1.0 + 1e-10)))
    with pytest.raises(AssertionError):
        assert_same(ref, backend(off, "numba", mode="sampled", t_end=T_SAMPLED), SAME_RTOL)


@pytest.mark.parametrize(("law", "friction"), [("virtual-ff", "model"), ("oracle-ff", "zero"),
                                               ("paper", "zero")])
def test_every_law_compiles_identically(paper: Scenario, law: str, friction: str) -> None:
    sc = dataclasses.replace(paper, follower_control=dataclasses.replace(
        paper.follower_control, law=law, friction_model=friction))
    assert_same(backend(sc, "numpy", mode="sampled", t_end=3.0),
                backend(sc, "numba", mode="sampled", t_end=3.0), SAME_RTOL)


def test_continuous_compiled_within_integration_tolerance(paper: Scenario) -> None:
    assert_same(backend(paper, "numpy", t_end=5.0), backend(paper, "numba", t_end=5.0),
                CONTINUOUS_TOL)


def test_controller_backends_agree_step_by_step(paper: Scenario,
                                                paper_continuous: Result) -> None:
    r = paper_continuous
    fast, slow = SyncController(paper, "numba"), SyncController(paper, "numpy")
    for k in range(0, 6000, 7):
        t, q_m, q, dq = float(r.t[k]), r["q_m"][k], r["q"][k], r["dq"][k]
        a = fast.step(t, q_m, q, dq).copy()
        b = slow.step(t, q_m, q, dq).copy()
        assert np.allclose(a, b, rtol=SAME_RTOL, atol=SAME_RTOL * np.max(np.abs(b)))
    assert np.allclose(fast.q_v, slow.q_v, rtol=0, atol=1e-13)
    assert np.allclose(fast.z, slow.z, rtol=0, atol=1e-13)
    for name, value in fast.last.items():
        assert np.allclose(value, slow.last[name], rtol=1e-12, atol=1e-12), name


def test_controller_reset_and_oracle_refusal(paper: Scenario) -> None:
    c = SyncController(paper)
    q0 = c.q_v
    c.step(0.0, np.array([-0.9, 2.4]), np.array([-0.5, 2.5]), np.zeros(2))
    c.step(0.001, np.array([-0.9, 2.4]), np.array([-0.5, 2.5]), np.zeros(2))
    assert not np.array_equal(c.q_v, q0)
    c.reset()
    assert np.array_equal(c.q_v, q0) and not c.z.any()
    oracle = dataclasses.replace(paper, follower_control=dataclasses.replace(
        paper.follower_control, law="oracle-ff"))
    with pytest.raises(ValueError, match="oracle-ff"):
        SyncController(oracle).step(0.0, np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="backend: 'fused' covers URDF arms"):
        SyncController(paper, "fused")


def test_fused_6dof_controller_equals_numpy() -> None:
    """ur5-to-ur10: fewest Pinocchio calls + one compiled call vs the numpy laws."""
    sc = armsync.load_scenario("ur5-to-ur10")
    a = backend(sc, "numpy", mode="sampled", t_end=1.0)
    b = backend(sc, "fused", mode="sampled", t_end=1.0)
    assert_same(a, b, SAME_RTOL)
    assert SyncController(sc).backend == "numba"  # compiled end to end; fused by name
    for law in ("virtual-ff", "oracle-ff"):
        s2 = dataclasses.replace(sc, follower_control=dataclasses.replace(
            sc.follower_control, law=law, friction_model="zero"))
        assert_same(backend(s2, "numpy", mode="sampled", t_end=0.2),
                    backend(s2, "fused", mode="sampled", t_end=0.2), SAME_RTOL)


@pytest.mark.parametrize("arm", ["leader", "follower"])
def test_compiled_ode_plant_equals_the_numpy_plant(paper: Scenario, arm: str) -> None:
    """The hardware loop's two-link plant: compiled RK4 against the numpy RK4."""
    from armsync.engines.plants import OdePlant

    model = getattr(paper, arm)
    rng = np.random.default_rng(7)
    q0, dq0 = np.array([0.3, 1.2]), np.array([0.1, -0.2])
    fast, ref = OdePlant(model, q0, dq0, 2), OdePlant(model, q0, dq0, 2, compiled=False)
    assert fast._c is model.coeffs and ref._c is model  # compiled and numpy paths
    for _ in range(2000):
        tau = rng.normal(0.0, 500.0, 2)
        fast.step(tau, 1e-3)
        ref.step(tau, 1e-3)
    assert np.max(np.abs(ref.q - q0)) > 0.1  # it moved
    np.testing.assert_allclose(fast.q, ref.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.dq, ref.dq, rtol=0, atol=1e-12)
