"""Nothing lost, nobody in (issue 29): a singular configuration and a refused call.

A singular (or near-singular) follower or virtual-manipulator configuration puts the
controller in its safe mode before any law divides, identically on every backend; a refused
call (``ControllerInputError``, ``NonFiniteCommand``) leaves every piece of state as it was.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import pytest

import armsync
from armsync.errors import InputError
from armsync.live.controller import ControllerInputError, NonFiniteCommand, SyncController
from armsync.models.pose import coordinate_singularity

Q_M, Q, DQ = np.array([-0.92, 2.40]), np.array([-0.49, 2.54]), np.array([0.1, -0.2])
BACKENDS = ("numba", "numpy")
#: The paper's follower stretched out (q2 = 0), folded back (q2 = pi), and near-singular
#: (|sin q2| = 5e-4, below the scenario's singular_threshold of 1e-3).
SINGULAR = (np.array([0.3, 0.0]), np.array([0.3, math.pi]), np.array([0.3, 5e-4]))


@pytest.fixture(scope="module")
def paper() -> armsync.Scenario:
    return armsync.load_scenario("paper")


@pytest.fixture(scope="module")
def ur() -> armsync.Scenario:
    return armsync.load_scenario("ur5-to-ur10")


def _controller(sc: armsync.Scenario, backend: str) -> SyncController:
    return SyncController(sc, backend=backend)  # type: ignore[arg-type]


def _snapshot(ctrl: SyncController) -> tuple[bytes, ...]:
    """Every piece of the controller's state, as bytes (NaN compares equal to itself)."""
    return (ctrl.state.tobytes(), ctrl.watch.tobytes(), ctrl._D.tobytes(),
            repr(ctrl.events).encode())


def _hold(sc: armsync.Scenario, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    return np.asarray(sc.follower.gravity(q)) - sc.safety.stop_damping * dq


@pytest.mark.parametrize("q", SINGULAR, ids=("q2=0", "q2=pi", "near"))
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_singular_follower_enters_safe_mode_with_the_finite_hold(
        paper: armsync.Scenario, backend: str, q: np.ndarray) -> None:
    ctrl = _controller(paper, backend)
    ctrl.command(0.0, Q_M, Q, DQ)
    with np.errstate(all="raise"):  # no division by zero anywhere
        tau = ctrl.command(0.001, Q_M, q, DQ)
    np.testing.assert_allclose(tau, _hold(paper, q, DQ), rtol=1e-12)
    assert ctrl.steps == 2 and ctrl.safe_mode_since == 0.001
    assert ctrl.events == [{"t_s": 0.001, "event": "safe-mode", "reason":
                            "singular follower configuration (singularity measure below "
                            "0.001)"}]
    # latched, as every safe mode: away from the singularity it still holds
    np.testing.assert_allclose(ctrl.command(0.002, Q_M, Q, DQ), _hold(paper, Q, DQ),
                               rtol=1e-12)
    assert len(ctrl.events) == 1


@pytest.mark.parametrize("entry", ["command", "step"])
def test_the_singular_rule_is_the_same_on_every_backend(paper: armsync.Scenario,
                                                        entry: str) -> None:
    torques = []
    for backend in BACKENDS:
        ctrl = _controller(paper, backend)
        call: Callable[..., np.ndarray] = getattr(ctrl, entry)
        torques.append([call(0.0, Q_M, q, DQ) for q in SINGULAR])  # from the first call on
        assert ctrl.events[0]["reason"].startswith("singular follower configuration")
    np.testing.assert_allclose(torques[0], torques[1], rtol=1e-13)
    np.testing.assert_allclose(torques[0], [_hold(paper, q, DQ) for q in SINGULAR],
                               rtol=1e-12)  # the finite, bounded hold


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_singular_virtual_manipulator_enters_safe_mode(paper: armsync.Scenario,
                                                         backend: str) -> None:
    ctrl = _controller(paper, backend)
    ctrl.reset(q_v=np.array([-0.9, 0.0]))  # the leader's copy stretched out
    tau = ctrl.command(0.0, Q_M, Q, DQ)
    np.testing.assert_allclose(tau, _hold(paper, Q, DQ), rtol=1e-12)
    assert ctrl.events[0]["reason"] == ("singular virtual manipulator configuration "
                                        "(singularity measure below 0.001)")
    np.testing.assert_array_equal(ctrl.q_v, [-0.9, 0.0])  # the laws did not run


@pytest.mark.parametrize("backend", BACKENDS)
def test_law_step_refuses_a_singular_configuration_and_changes_nothing(
        paper: armsync.Scenario, backend: str) -> None:
    ctrl, fresh = _controller(paper, backend), _controller(paper, backend)
    ctrl.law_step(0.0, Q_M, Q, DQ)
    fresh.law_step(0.0, Q_M, Q, DQ)
    before = _snapshot(ctrl)
    for q in SINGULAR:
        with pytest.raises(NonFiniteCommand, match="singular follower configuration"):
            ctrl.law_step(0.5, Q_M, q, DQ)
    assert _snapshot(ctrl) == before
    np.testing.assert_array_equal(ctrl.law_step(0.001, Q_M, Q, DQ),
                                  fresh.law_step(0.001, Q_M, Q, DQ))


def test_the_fused_urdf_controller_enters_the_same_safe_mode(ur: armsync.Scenario) -> None:
    q_m = ur.leader.inverse_kinematics(np.asarray(ur.initial.x_m))
    q = ur.follower.inverse_kinematics(np.asarray(ur.initial.x))
    bad = q.copy()
    bad[2] = 0.0  # the elbow stretched out
    assert ur.follower.singularity_measure(bad) < ur.simulation.singular_threshold
    dq = np.full(6, 0.01)
    taus = []
    for backend in ("fused", "numpy"):
        ctrl = _controller(ur, backend)
        ctrl.command(0.0, q_m, q, dq)
        taus.append(ctrl.command(0.001, q_m, bad, dq))
        assert ctrl.safe_mode_since == 0.001
        assert ctrl.events[0]["reason"].startswith("singular follower configuration")
        np.testing.assert_allclose(taus[-1], _hold(ur, bad, dq), rtol=1e-9)
        with pytest.raises(NonFiniteCommand, match="singular follower configuration"):
            ctrl.law_step(0.002, q_m, bad, dq)
    np.testing.assert_allclose(taus[0], taus[1], rtol=1e-12)


@numba.njit(cache=False)
def _compiled_measure(H, J6, R_ref, rows):  # noqa: ANN001, ANN202
    return coordinate_singularity(H, J6, R_ref, rows)


def test_the_compiled_pose_measure_is_the_models(ur: armsync.Scenario) -> None:
    """The fused controller's compiled measure is the model's (one function, two runs)."""
    rng = np.random.default_rng(29)
    panda = armsync.load_scenario("ur5-to-panda").follower
    so101 = armsync.load_scenario("so101-to-ur5").leader
    for arm in (ur.leader, ur.follower, panda, so101):
        for _ in range(20):
            q = rng.uniform(-3.0, 3.0, arm.n)
            H, J6 = arm.raw_placement_jacobian(q)
            got = _compiled_measure(np.asarray(H), np.asarray(J6), arm.reference_rotation,
                                    arm.coordinate_rows)
            assert got == pytest.approx(arm.singularity_measure(q), rel=1e-12, abs=1e-15)


# -- a refused call changes nothing ---------------------------------------------------
BAD_CALLS: list[tuple[str, tuple[Any, ...], str]] = [
    ("law_step", (5.0, np.zeros(3), Q, DQ), "q_m"),
    ("law_step", (5.0, Q_M, Q, DQ, np.zeros(3)), "dx_m"),
    ("command", (5.0, Q_M, Q[:1], DQ), "q"),
    ("step", (5.0, Q_M, Q, [1.0]), "dq"),
    ("command", (10**400, Q_M, Q, DQ), "t"),
    ("law_step", (-10**400, Q_M, Q, DQ), "t"),
    ("step", (10**400, Q_M, Q, DQ), "t"),
    ("command", (5.0, Q_M + 1e-3j, Q, DQ), "q_m"),
    ("command", (5.0, [-0.92 + 1j, 2.40], Q, DQ), "q_m"),
    ("step", (5.0, Q_M, Q.astype(complex), DQ), "q"),
    ("law_step", (5.0, Q_M, Q, [0.0, 1j]), "dq"),
    ("command", (5.0, Q_M, Q, DQ, np.zeros(2, complex)), "dx_m"),
    ("command", (5.0, Q_M, Q, [True, False]), "dq"),
    ("command", (1j, Q_M, Q, DQ), "t"),
]


@pytest.mark.parametrize(("entry", "args", "name"), BAD_CALLS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_refused_call_changes_no_state(paper: armsync.Scenario, backend: str, entry: str,
                                         args: tuple[Any, ...], name: str) -> None:
    ctrl, fresh = _controller(paper, backend), _controller(paper, backend)
    for c in (ctrl, fresh):
        c.command(0.0, Q_M, Q, DQ)
    before = _snapshot(ctrl)
    with pytest.raises(ControllerInputError, match=rf"^{name}: "):
        getattr(ctrl, entry)(*args)
    assert _snapshot(ctrl) == before
    # the clock did not move: a later call at 1 ms is the same as if nothing happened
    np.testing.assert_array_equal(ctrl.command(0.001, Q_M, Q, DQ),
                                  fresh.command(0.001, Q_M, Q, DQ))
    assert _snapshot(ctrl) == _snapshot(fresh)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_refused_non_finite_command_changes_no_state(paper: armsync.Scenario,
                                                       backend: str) -> None:
    ctrl, fresh = _controller(paper, backend), _controller(paper, backend)
    for c in (ctrl, fresh):
        c.command(0.0, Q_M, Q, DQ)
    before = _snapshot(ctrl)
    with pytest.raises(NonFiniteCommand, match="^step 2 at t = 0.0005 s: non-finite torque"):
        ctrl.command(0.0005, Q_M, np.array([np.nan, 2.54]), DQ)  # the laws' torque is NaN
    assert _snapshot(ctrl) == before and ctrl.steps == 1
    np.testing.assert_array_equal(ctrl.command(0.001, Q_M, Q, DQ),
                                  fresh.command(0.001, Q_M, Q, DQ))
    assert _snapshot(ctrl) == _snapshot(fresh)


@pytest.mark.parametrize("backend", BACKENDS)
def test_reset_refuses_bad_virtual_states_naming_them(paper: armsync.Scenario,
                                                      backend: str) -> None:
    ctrl = _controller(paper, backend)
    ctrl.command(0.0, Q_M, Q, DQ)
    before = _snapshot(ctrl)
    for kw, name in (({"q_v": [1.0, 2.0, 3.0]}, "q_v"), ({"q_v": [1.0 + 1j, 2.0]}, "q_v"),
                     ({"q_v": [np.nan, 2.0]}, "q_v"), ({"z": [0.0]}, "z"),
                     ({"z": 0.0}, "z")):
        with pytest.raises(ControllerInputError, match=rf"^{name}: "):
            ctrl.reset(**kw)
    assert _snapshot(ctrl) == before


def test_another_velocity_source_is_refused_not_ignored() -> None:
    """Another velocity source runs, or is refused naming the field: never ignored (issue 24).

    The estimators run (tests/test_controller_sources.py); the oracle only with the true
    leader velocity (``step`` refuses it); Rodriguez-Nijmeijer needs the leader's commanded
    torque, which the controller does not have.
    """
    sc = armsync.load_scenario("paper")
    sim = dataclasses.replace(sc.simulation, mode="sampled")

    def with_source(source: str) -> armsync.Scenario:
        fc = dataclasses.replace(sc.follower_control, velocity_source=source)
        return dataclasses.replace(sc, follower_control=fc, simulation=sim)

    with pytest.raises(ControllerInputError,
                       match="^follower_control.velocity_source: 'rodriguez-nijmeijer'"):
        SyncController(with_source("rodriguez-nijmeijer"))
    with pytest.raises(InputError, match="^follower_control.velocity_source: 'oracle'"):
        SyncController(with_source("oracle")).step(0.0, Q_M, Q, DQ)
    virtual = SyncController(sc).step(0.0, Q_M, Q, DQ)
    for source in ("finite-difference", "dirty-derivative", "high-gain-observer"):
        ctrl = SyncController(with_source(source))
        assert ctrl.source == source and ctrl.estimator is not None
        tau = ctrl.step(0.0, Q_M, Q, DQ)
        assert np.all(np.isfinite(tau)) and not np.array_equal(tau, virtual)
