"""SyncController with another leader-velocity source is the simulator's step (issue 24).

The estimator sources (finite-difference, dirty-derivative, high-gain observer) and the
oracle run in the controller the step the realistic loop runs
(:func:`armsync.control.sync.make_source_step`), behind the same safety layer as the
virtual manipulator. Fed a sampled run's measurements in order, a fresh controller gives
the run's torques; a refused call leaves the estimator's record as it was; a missing
sample is held, a long gap stops the follower; Rodriguez-Nijmeijer (it needs the leader's
commanded torque) is refused.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

import armsync
from armsync.errors import InputError
from armsync.live.controller import ControllerInputError, NonFiniteCommand, SyncController
from armsync.loop.state import leader_samples

ESTIMATORS = ("finite-difference", "dirty-derivative", "high-gain-observer")
SOURCES = (*ESTIMATORS, "oracle")
#: (scenario, controller backend, horizon [s]): two-link compiled, URDF fused (n = m and a
#: 5-joint recorded leader on a 6-joint follower), and the numpy path.
PAIRS = (("paper", "numba", 5.0), ("ur5-to-ur10", "fused", 0.5),
         ("so101-to-ur5", "fused", 0.5), ("paper", "numpy", 1.0))
#: Same composition, the same or a differently ordered evaluation of the same terms
#: (the simulator's URDF loop reads Pinocchio through the model objects): round-off.
TORQUE_RTOL = 1e-9
Q_M, Q, DQ = np.array([-0.92, 2.40]), np.array([-0.49, 2.54]), np.array([0.1, -0.2])


def with_source(name: str, source: str, t_end: float | None = None,
                backend: Any = "auto") -> armsync.Scenario:
    """Scenario ``name`` with ``velocity_source = source``, sampled, up to ``t_end``."""
    sc = armsync.load_scenario(name)
    fc = dataclasses.replace(sc.follower_control, velocity_source=source)
    sim = dataclasses.replace(sc.simulation, mode="sampled", backend=backend,
                              t_end=sc.simulation.t_end if t_end is None
                              else min(t_end, sc.simulation.t_end))
    return dataclasses.replace(sc, follower_control=fc, simulation=sim)


def _relative(out: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(out - ref)) / max(float(np.max(np.abs(ref))), 1e-300))


def _snapshot(ctrl: SyncController) -> tuple[bytes, ...]:
    """Every piece of the controller's state as bytes (its one buffer, and the events)."""
    assert ctrl.estimator is not None
    return ctrl._blob.tobytes(), ctrl.estimator.tobytes(), repr(ctrl.events).encode()


@pytest.mark.parametrize("source", SOURCES)
@pytest.mark.parametrize(("name", "backend", "t_end"), PAIRS,
                         ids=[f"{n}-{b}" for n, b, _ in PAIRS])
def test_the_controller_gives_the_sampled_runs_torques(name: str, backend: str,
                                                       t_end: float, source: str) -> None:
    """A fresh controller fed the run's measurements in order gives its torques."""
    sc = with_source(name, source, t_end, backend)
    res = armsync.simulate(sc)
    assert res.status == "ok"
    ctrl = SyncController(sc, backend=backend)  # type: ignore[arg-type]
    assert ctrl.backend == backend and ctrl.source == source
    _, arrived = leader_samples(sc, res.t)
    recorded = arrived.size > 0  # the receiver's sample (q_m_meas), new only on arrival
    q_m = res["q_m_meas"] if recorded else res["q_m"]
    worst = 0.0
    for k in range(len(res.t)):
        qm = None if recorded and not arrived[k] else q_m[k]
        dx_m = res["dx_m"][k] if source == "oracle" else None
        out = ctrl.command(float(res.t[k]), qm, res["q"][k], res["dq"][k], dx_m)
        worst = max(worst, _relative(out, res["tau"][k]))
    assert worst <= TORQUE_RTOL, f"{name}/{source} ({backend}): {worst:.2e}"
    assert ctrl.safe_mode_since is None and ctrl.events == []
    assert ctrl.leader_samples_missed == (int(np.sum(np.logical_not(arrived))) if recorded
                                          else 0)
    # the diagnostics are the run's signals: the reference in x_v/dx_v, e_v, z = 0
    m = ctrl.m
    for key in ("x_v", "dx_v", "e_v", "x", "e", "s"):
        np.testing.assert_allclose(ctrl.last[key], res[key][-1, :m], rtol=1e-9, atol=1e-12,
                                   err_msg=key)
    np.testing.assert_array_equal(ctrl.last["z"], np.zeros(m))
    np.testing.assert_allclose(ctrl.last["e_v"], ctrl.last["x_v"] - ctrl.last["x_m"],
                               rtol=0, atol=1e-15)
    assert np.all(np.isnan(ctrl.q_v)) and ctrl.q_v.shape == (ctrl.n_m,)
    np.testing.assert_array_equal(ctrl.z, np.zeros(m))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_law_step_is_the_bare_sample_of_the_run(backend: str) -> None:
    """``law_step`` (no safety layer) gives the same torques while no sample is missing."""
    sc = with_source("paper", "high-gain-observer", 1.0, backend)
    res = armsync.simulate(sc)
    ctrl = SyncController(sc, backend=backend)  # type: ignore[arg-type]
    worst = max(_relative(ctrl.law_step(float(res.t[k]), res["q_m"][k], res["q"][k],
                                        res["dq"][k]), res["tau"][k])
                for k in range(len(res.t)))
    assert worst <= TORQUE_RTOL
    assert ctrl.steps == 0  # the watchdog never ran


# -- refused, held, stopped ------------------------------------------------------------
BAD_CALLS: list[tuple[str, tuple[Any, ...], str]] = [
    ("command", (5.0, np.zeros(3), Q, DQ), "q_m"),
    ("command", (5.0, Q_M, Q[:1], DQ), "q"),
    ("command", (5.0, Q_M, Q, [1.0]), "dq"),
    ("command", (5.0, Q_M + 1e-3j, Q, DQ), "q_m"),
    ("command", (5.0, Q_M, Q, DQ, np.zeros(3)), "dx_m"),
    ("command", (-1.0, Q_M, Q, DQ), "t"),
    ("command", (math.inf, Q_M, Q, DQ), "t"),
    ("law_step", (5.0, Q_M, [True, False], DQ), "q"),
    ("step", (5.0, Q_M, Q, DQ.astype(complex)), "dq"),
]


@pytest.mark.parametrize(("entry", "args", "name"), BAD_CALLS)
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_refused_call_leaves_the_estimator_unchanged(backend: str, entry: str,
                                                       args: tuple[Any, ...],
                                                       name: str) -> None:
    sc = with_source("paper", "dirty-derivative")
    ctrl, fresh = (SyncController(sc, backend=backend) for _ in range(2))  # type: ignore[arg-type]
    for c in (ctrl, fresh):
        c.command(0.0, Q_M, Q, DQ)
        c.command(0.001, Q_M + 1e-4, Q, DQ)
    assert ctrl.estimator is not None and np.any(ctrl.estimator[0]["v"] != 0)
    before = _snapshot(ctrl)
    with pytest.raises(ControllerInputError, match=rf"^{name}: "):
        getattr(ctrl, entry)(*args)
    assert _snapshot(ctrl) == before
    np.testing.assert_array_equal(ctrl.command(0.002, Q_M + 2e-4, Q, DQ),
                                  fresh.command(0.002, Q_M + 2e-4, Q, DQ))
    assert _snapshot(ctrl) == _snapshot(fresh)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_non_finite_torque_is_refused_and_undone(backend: str) -> None:
    sc = with_source("paper", "finite-difference")
    ctrl, fresh = (SyncController(sc, backend=backend) for _ in range(2))  # type: ignore[arg-type]
    for c in (ctrl, fresh):
        c.command(0.0, Q_M, Q, DQ)
    before = _snapshot(ctrl)
    with pytest.raises(NonFiniteCommand, match="non-finite torque"):
        ctrl.command(0.001, Q_M + 1e-4, np.array([np.nan, 2.54]), DQ)  # the estimator ran
    assert _snapshot(ctrl) == before
    np.testing.assert_array_equal(ctrl.command(0.001, Q_M + 1e-4, Q, DQ),
                                  fresh.command(0.001, Q_M + 1e-4, Q, DQ))


def test_the_fused_controller_undoes_a_refused_call() -> None:
    sc = with_source("ur5-to-ur10", "high-gain-observer", 0.5, "fused")
    q_m = sc.leader.inverse_kinematics(np.asarray(sc.initial.x_m))
    q = sc.follower.inverse_kinematics(np.asarray(sc.initial.x))
    ctrl = SyncController(sc, backend="fused")
    ctrl.command(0.0, q_m, q, np.zeros(6))
    ctrl.command(0.001, q_m + 1e-4, q, np.zeros(6))
    before = _snapshot(ctrl)
    for args in ((0.002, q_m[:5], q, np.zeros(6)), (0.002, q_m, q, np.zeros(6), [0.0])):
        with pytest.raises(ControllerInputError):
            ctrl.command(*args)
    with pytest.raises(NonFiniteCommand):
        ctrl.command(0.002, q_m, np.full(6, np.nan), np.zeros(6))
    assert _snapshot(ctrl) == before


@pytest.mark.parametrize("source", ESTIMATORS)
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_missing_sample_holds_the_last_one(backend: str, source: str) -> None:
    sc = with_source("paper", source)
    held, repeated = (SyncController(sc, backend=backend) for _ in range(2))  # type: ignore[arg-type]
    for c in (held, repeated):
        c.command(0.0, Q_M, Q, DQ)
        c.command(0.001, Q_M + 1e-4, Q, DQ)
    gaps: tuple[Any, ...] = (None, np.array([np.nan, 2.40]), None)
    for k, gap in enumerate(gaps, start=2):
        t = k * 0.001
        np.testing.assert_array_equal(held.command(t, gap, Q, DQ),
                                      repeated.command(t, Q_M + 1e-4, Q, DQ))
    assert held.leader_samples_missed == 3 and repeated.leader_samples_missed == 0
    assert held.estimator is not None and repeated.estimator is not None
    assert held.estimator.tobytes() == repeated.estimator.tobytes()
    np.testing.assert_array_equal(held.last["x_m"], repeated.last["x_m"])


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_long_gap_enters_safe_mode_and_reset_restarts_the_estimator(backend: str) -> None:
    sc = with_source("paper", "high-gain-observer")
    ctrl = SyncController(sc, backend=backend)  # type: ignore[arg-type]
    timeout, rate = sc.safety.leader_timeout_s, sc.simulation.sample_rate_hz
    ctrl.command(0.0, Q_M, Q, DQ)
    k = 1
    while ctrl.safe_mode_since is None:
        tau = ctrl.command(k / rate, None, Q, DQ)
        k += 1
    assert k / rate > timeout
    assert str(ctrl.events[0]["reason"]).startswith(
        ("no valid leader sample", "more than"))  # the clock's rule, or the count's
    hold = np.asarray(sc.follower.gravity(Q)) - sc.safety.stop_damping * DQ
    np.testing.assert_allclose(tau, hold, rtol=1e-12)
    np.testing.assert_allclose(ctrl.command(k / rate, Q_M, Q, DQ), hold, rtol=1e-12)  # latched
    ctrl.reset()
    fresh = SyncController(sc, backend=backend)  # type: ignore[arg-type]
    assert ctrl.safe_mode_since is None and ctrl.events == []
    assert ctrl.estimator is not None and fresh.estimator is not None
    assert ctrl.estimator.tobytes() == fresh.estimator.tobytes()
    np.testing.assert_array_equal(ctrl.command(0.0, Q_M, Q, DQ), fresh.command(0.0, Q_M, Q, DQ))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_singular_follower_stops_a_source(backend: str) -> None:
    sc = with_source("paper", "finite-difference")
    ctrl = SyncController(sc, backend=backend)  # type: ignore[arg-type]
    ctrl.command(0.0, Q_M, Q, DQ)
    bad = np.array([0.3, 0.0])  # stretched out
    tau = ctrl.command(0.001, Q_M, bad, DQ)
    hold = np.asarray(sc.follower.gravity(bad)) - sc.safety.stop_damping * DQ
    np.testing.assert_allclose(tau, hold, rtol=1e-12)
    assert str(ctrl.events[0]["reason"]).startswith("singular follower configuration")
    with pytest.raises(NonFiniteCommand, match="singular follower configuration"):
        ctrl.law_step(0.002, Q_M, bad, DQ)


def test_the_estimator_starts_at_the_scenarios_first_leader_position() -> None:
    sc = with_source("paper", "high-gain-observer")
    ctrl = SyncController(sc)
    assert ctrl.estimator is not None
    x_m0 = np.asarray(sc.initial.x_m, dtype=float)
    np.testing.assert_allclose(ctrl.estimator[0]["x_hat"], x_m0, atol=1e-12)
    assert math.isnan(ctrl.estimator[0]["t_prev"])


def test_the_oracle_needs_the_true_leader_velocity() -> None:
    sc = with_source("paper", "oracle")
    ctrl = SyncController(sc)
    with pytest.raises(InputError, match="^follower_control.velocity_source: 'oracle'"):
        ctrl.step(0.0, Q_M, Q, DQ)
    with pytest.raises(ControllerInputError, match="^dx_m: the 'oracle'"):
        ctrl.command(0.0, Q_M, Q, DQ)
    with pytest.raises(ControllerInputError, match="^dx_m: the 'oracle'"):
        ctrl.law_step(0.0, Q_M, Q, DQ)
    assert ctrl.steps == 0
    v = np.array([0.01, -0.02])
    np.testing.assert_array_equal(ctrl.last["dx_v"], np.zeros(2))
    ctrl.command(0.0, Q_M, Q, DQ, v)
    np.testing.assert_array_equal(ctrl.last["dx_v"], v)  # v_ref is the velocity given


def test_a_source_has_no_virtual_manipulator_to_reset() -> None:
    ctrl = SyncController(with_source("paper", "finite-difference"))
    cases: tuple[tuple[dict[str, Any], str], ...] = (({"q_v": np.array([0.1, 0.2])}, "q_v"),
                                                     ({"z": np.zeros(2)}, "z"))
    for kw, name in cases:
        with pytest.raises(ControllerInputError, match=rf"^{name}: the velocity source"):
            ctrl.reset(**kw)


def test_rodriguez_nijmeijer_is_refused_naming_the_field() -> None:
    with pytest.raises(ControllerInputError, match=r"^follower_control.velocity_source: "
                                                   r"'rodriguez-nijmeijer'.*commanded torque"):
        SyncController(with_source("paper", "rodriguez-nijmeijer"))
