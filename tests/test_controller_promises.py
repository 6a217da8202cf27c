"""The embeddable controller keeps its promises (issue 17, first group): it never returns a
non-finite torque, in any branch; a returned array is never changed by a later call; the
watchdog does not trust the caller's clock; bad arguments are refused at the boundary."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import armsync
from armsync.live.controller import ControllerInputError, NonFiniteCommand, SyncController

Q_M, Q, DQ = np.array([-0.92, 2.40]), np.array([-0.49, 2.54]), np.zeros(2)
BACKENDS = ("numba", "numpy")


@pytest.fixture(scope="module")
def paper() -> armsync.Scenario:
    return armsync.load_scenario("paper")


def _controller(sc: armsync.Scenario, backend: str) -> SyncController:
    return SyncController(sc, backend=backend)  # type: ignore[arg-type]


@pytest.mark.parametrize("backend", BACKENDS)
def test_safe_mode_with_a_broken_follower_encoder_holds_the_last_finite_state(
        paper: armsync.Scenario, backend: str) -> None:
    ctrl = _controller(paper, backend)
    ctrl.command(0.0, Q_M, Q, DQ)
    for k in range(1, 25):  # the leader link goes silent: safe mode at 21 ms
        ctrl.command(k * 1e-3, None, Q, DQ)
    assert ctrl.safe_mode_since == pytest.approx(0.021)
    nan_q = ctrl.command(0.025, None, np.array([np.nan, 2.54]), DQ)
    inf_dq = ctrl.command(0.026, None, Q, np.array([np.inf, 0.0]))
    np.testing.assert_allclose(nan_q, paper.follower.gravity(Q), rtol=1e-12)  # at rest
    np.testing.assert_allclose(inf_dq, paper.follower.gravity(Q), rtol=1e-12)
    assert np.all(np.isfinite(nan_q)) and np.all(np.isfinite(inf_dq))


@pytest.mark.parametrize("backend", BACKENDS)
def test_no_finite_follower_state_ever_is_refused_not_sent(paper: armsync.Scenario,
                                                           backend: str) -> None:
    ctrl = _controller(paper, backend)
    with pytest.raises(NonFiniteCommand, match="non-finite torque"):
        ctrl.command(0.0, None, np.array([np.nan, np.nan]), DQ)


@pytest.mark.parametrize("backend", BACKENDS)
def test_before_the_first_sample_the_rule_is_the_timeout_not_zero(paper: armsync.Scenario,
                                                                   backend: str) -> None:
    ctrl = _controller(paper, backend)
    for k in range(20):  # 0 .. 19 ms without a leader sample: hold, not latched
        tau = ctrl.command(k * 1e-3, None, Q, DQ)
        np.testing.assert_allclose(tau, paper.follower.gravity(Q), rtol=1e-12)
    assert ctrl.safe_mode_since is None
    ctrl.command(0.020, Q_M, Q, DQ)  # the first sample arrives in time: the laws run
    assert ctrl.safe_mode_since is None and not np.allclose(ctrl.last["tau"],
                                                            paper.follower.gravity(Q))
    late = _controller(paper, backend)
    for k in range(22):
        late.command(k * 1e-3, None, Q, DQ)
    assert late.safe_mode_since == pytest.approx(0.021)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_returned_torque_is_never_changed_by_a_later_call(paper: armsync.Scenario,
                                                            backend: str) -> None:
    ctrl = _controller(paper, backend)
    first = ctrl.command(0.0, Q_M, Q, DQ)
    kept = first.copy()
    with pytest.raises(NonFiniteCommand):
        ctrl.command(0.001, Q_M, np.array([np.nan, 2.54]), DQ)  # the laws fail
    second = ctrl.command(0.002, Q_M, Q + 0.01, DQ)
    np.testing.assert_array_equal(first, kept)
    assert second is not first and not np.array_equal(second, first)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_watchdog_does_not_trust_the_clock(paper: armsync.Scenario, backend: str) -> None:
    stuck = _controller(paper, backend)
    stuck.command(0.0, Q_M, Q, DQ)
    for _ in range(21):  # a stuck clock and a silent leader: 20 misses fit in 20 ms, + 1
        stuck.command(0.0, None, Q, DQ)
    assert stuck.safe_mode_since is None
    stuck.command(0.0, None, Q, DQ)
    assert stuck.safe_mode_since == 0.0 and "stuck clock" in stuck.events[0]["reason"]

    gap = _controller(paper, backend)
    gap.command(0.0, Q_M, Q, DQ)
    tau = gap.command(0.5, Q_M, Q, DQ)  # not called for 0.5 s: no 0.5 s Euler step
    assert gap.safe_mode_since == 0.5 and "not called" in gap.events[0]["reason"]
    np.testing.assert_allclose(tau, paper.follower.gravity(Q), rtol=1e-12)

    back = _controller(paper, backend)
    back.command(1.0, Q_M, Q, DQ)
    for t, match in ((0.5, "the clock went backwards"), (np.nan, "must be finite"),
                     (np.inf, "must be finite"), ("1.0", "expected a time")):
        with pytest.raises(ControllerInputError, match=rf"^t: {match}"):
            back.command(t, Q_M, Q, DQ)  # type: ignore[arg-type]
    q_v = back.q_v
    back.command(1.001, Q_M, Q, DQ)  # the rejected calls changed nothing
    assert back.steps == 2 and np.all(np.isfinite(back.q_v)) and np.allclose(back.q_v, q_v,
                                                                             atol=1e-2)


@pytest.mark.parametrize(("args", "name"), [
    ((np.zeros(3), Q, DQ, None), "q_m"),
    ((Q_M, Q[:1], DQ, None), "q"),
    ((Q_M, Q, None, None), "dq"),
    ((Q_M, Q, ["a", "b"], None), "dq"),
    ((Q_M, Q, DQ, np.zeros(3)), "dx_m"),
    ((Q_M, [[1.0, 2.0]], DQ, None), "q"),
])
@pytest.mark.parametrize("backend", BACKENDS)
def test_wrong_shapes_are_refused_naming_the_argument(paper: armsync.Scenario, backend: str,
                                                      args: tuple[Any, ...], name: str) -> None:
    ctrl = _controller(paper, backend)
    with pytest.raises(ControllerInputError, match=rf"^{name}: expected 2 numbers"):
        ctrl.command(0.0, *args)
    with pytest.raises(ControllerInputError, match=rf"^{name}: expected 2 numbers"):
        ctrl.law_step(0.0, *args)
    assert ctrl.steps == 0


@pytest.mark.parametrize("kind", ["numba", "fused"])
def test_the_urdf_controller_keeps_the_same_promises(kind: str) -> None:
    sc = armsync.load_scenario("ur5-to-ur10")
    ctrl = SyncController(sc, kind)  # type: ignore[arg-type]
    assert ctrl.backend == kind
    q_m = sc.leader.inverse_kinematics(np.asarray(sc.initial.x_m))
    q = sc.follower.inverse_kinematics(np.asarray(sc.initial.x))
    dq = np.zeros(6)
    ctrl.command(0.0, q_m, q, dq)
    for k in range(1, 25):
        ctrl.command(k * 1e-3, None, q, dq)
    bad = q.copy()
    bad[2] = np.nan
    tau = ctrl.command(0.025, None, bad, np.full(6, np.inf))
    g = sc.follower.gravity(q)  # numba: the compiled chain's, Pinocchio's to round-off
    np.testing.assert_allclose(tau, g, rtol=1e-9, atol=1e-12 * np.max(np.abs(g)))
    with pytest.raises(ControllerInputError, match="^q: expected 6 numbers"):
        ctrl.command(0.026, None, q[:5], dq)


@pytest.mark.parametrize("backend", BACKENDS)
def test_random_bad_measurements_never_give_a_non_finite_torque(paper: armsync.Scenario,
                                                                backend: str) -> None:
    rng = np.random.default_rng(17)
    ctrl = _controller(paper, backend)
    specials = (np.nan, np.inf, -np.inf)
    refused = returned = 0
    for k in range(400):
        q_m = None if rng.random() < 0.2 else Q_M + rng.normal(0, 0.01, 2)
        q, dq = Q + rng.normal(0, 0.01, 2), rng.normal(0, 0.1, 2)
        for v in (q_m, q, dq):
            if v is not None and rng.random() < 0.15:
                v[rng.integers(2)] = specials[rng.integers(3)]
        with np.errstate(invalid="ignore", over="ignore"):
            try:
                tau = ctrl.command(k * 1e-3, q_m, q, dq)
            except NonFiniteCommand:
                refused += 1
                continue
        assert np.all(np.isfinite(tau)), (k, q_m, q, dq, tau)
        returned += 1
    assert returned > 250 and refused > 0
