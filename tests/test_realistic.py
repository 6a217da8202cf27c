"""MuJoCo plant, sensors and actuators in the sampled-data loop."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.analysis.metrics import compute_metrics
from armsync.config import Scenario
from armsync.config.hardware import ActuatorSettings, PlantSettings, SensorSettings
from armsync.engines import realistic
from armsync.models import Planar2
from armsync.models.opspace import opspace_terms
from armsync.results.result import Result, empty_signals
from tests.conftest import with_sim

#: ODE and MuJoCo both take RK4 steps of 0.5 ms on the same rigid bodies once the rotor
#: coupling is removed: agreement to round-off accumulated over the run.
SAME_PHYSICS_TOL = 1e-10
#: Horizon of the plant comparisons: the initial transient, where q'' is largest [s].
T_COMPARE = 5.0
#: Safety factor on the quasi-static mismatch estimate for the closed loops' transients.
MISMATCH_SAFETY = 3.0
#: max over T_COMPARE of |x - x_ode|, |x_m - x_m,ode| with MuJoCo's plant [m]: measured
#: 1.41e-5 (the follower; the leader 4.1e-6), the lost coupling's physics, not round-off; a
#: factor 2 either way. mismatch_bound's quasi-static estimate (2.4e-3) is 170 times that: a
#: gap 100 times larger would pass it, so it only checks the measure's order.
MUJOCO_GAP_M = (7e-6, 3e-5)


def sampled(paper: Scenario, **changes: object) -> Scenario:
    return dataclasses.replace(with_sim(paper, mode="sampled", t_end=T_COMPARE), **changes)


def mismatch_bound(ode: Result) -> float:
    """Position error the lost coupling k_r2 I_m2 can cause, estimated from the ODE run.

    MuJoCo's diagonal armature drops dM = [[0, k], [k, 0]] with k = k_r2 I_m2 from each
    arm, a torque disturbance dM q''. Quasi-statically, the leader's linear error loop
    turns the acceleration disturbance J M^-1 dM q'' into an error of its size over K_p;
    the follower loop (28) holds the operational force J^-T dM q'' against
    K_p + Lambda (F_x + K_d) (from K_p e + (F + K_d) s = force, s = Lambda e at rest).
    """
    sc = ode.scenario
    t = ode.t
    worst_m = worst_f = 0.0
    for arm, q, dq, gains in (("leader", "q_m", "dq_m", None), ("follower", "q", "dq", 1)):
        model = sc.leader if arm == "leader" else sc.follower
        assert isinstance(model, Planar2)
        k = model.k_r2 * model.I_m2
        dM = np.array([[0.0, k], [k, 0.0]])
        ddq = np.gradient(ode[dq], t, axis=0)
        for i in range(10, t.size - 1, 10):
            op = opspace_terms(model, ode[q][i], ode[dq][i])
            if gains is None:
                a_d = op.J @ np.linalg.solve(model.mass_matrix(ode[q][i]), dM @ ddq[i])
                worst_m = max(worst_m, float(np.linalg.norm(a_d)) / 200.0)
            else:
                fc = sc.follower_control
                force = np.linalg.solve(op.J.T, dM @ ddq[i])
                stiff = fc.K_p + fc.Lambda @ (op.F_x + fc.K_d)
                worst_f = max(worst_f, float(np.linalg.norm(np.linalg.solve(stiff, force))))
    # the follower also inherits the leader's (through the virtual manipulator) error
    return MISMATCH_SAFETY * (worst_m + worst_f + worst_m)


def test_ode_and_mujoco_agree_within_the_rotor_coupling_mismatch(paper: Scenario) -> None:
    ode = armsync.simulate(sampled(paper))
    mj = armsync.simulate(sampled(paper, plant=PlantSettings(backend="mujoco")))
    assert mj.status == "ok"
    gap = max(float(np.max(np.linalg.norm(mj[k] - ode[k], axis=1))) for k in ("x", "x_m"))
    bound = mismatch_bound(ode)
    low, high = MUJOCO_GAP_M
    assert low < gap < high < bound < 1e-2, (gap, bound)


def test_without_the_mismatch_ode_and_mujoco_agree_to_round_off(paper: Scenario) -> None:
    sc = sampled(paper, leader=Planar2(I_m2=0.0), follower=Planar2(a1=1.2, a2=1.2, I_m2=0.0))
    ode = armsync.simulate(sc)
    mj = armsync.simulate(dataclasses.replace(sc, plant=PlantSettings(backend="mujoco")))
    for key in ("q", "q_m", "dq", "dq_m"):
        assert np.max(np.abs(mj[key] - ode[key])) < SAME_PHYSICS_TOL, key


def test_hardware_loop_with_ideal_parts_is_the_standard_loop(paper: Scenario) -> None:
    sc = with_sim(paper, mode="sampled", t_end=2.0)
    ref = armsync.simulate(sc)
    sig = empty_signals(sc.simulation.n_samples, sc)
    filled, failure, _ = realistic.run(sc, sig)
    assert failure is None and filled == ref.t.size
    for key in ref.signals:
        assert np.max(np.abs(sig[key] - ref[key])) <= 1e-12 * max(1.0, np.max(np.abs(ref[key])))


def run_sensors(paper: Scenario, t_end: float = 1.0, **kw: object) -> Result:
    sensors = SensorSettings(**kw)  # type: ignore[arg-type]
    return armsync.simulate(dataclasses.replace(with_sim(paper, mode="sampled", t_end=t_end),
                                                sensors=sensors))


def test_encoder_quantization_is_visible(paper: Scenario) -> None:
    r = run_sensors(paper, counts_per_rev=4096)
    step = 2 * np.pi / 4096
    counts = r["q_meas"] / step
    assert np.allclose(counts, np.round(counts), atol=1e-9)
    assert 0 < np.max(np.abs(r["q_meas"] - r["q"])) <= step / 2 + 1e-12
    assert r.status == "ok"


def test_delay_is_measurable_by_cross_correlation(paper: Scenario) -> None:
    r = run_sensors(paper, delay_s=0.005, t_end=2.0)
    true, meas = r["q_m"][:, 0], r["q_m_meas"][:, 0]
    # the lag that best aligns measured and true (cross-correlation in the least-squares
    # sense: |a|^2 + |b|^2 - 2 a.b, the energies being equal up to the ends)
    lags = np.arange(1, 20)
    misfit = [float(np.sum((meas[lag:] - true[:-lag]) ** 2)) for lag in lags]
    assert int(lags[int(np.argmin(misfit))]) == 5  # 5 ms at 1 kHz
    assert np.array_equal(meas[5:], true[:-5])  # and exactly: the sample of 5 ms before


def test_drop_fraction_is_as_configured(paper: Scenario) -> None:
    r = run_sensors(paper, drop_probability=0.1, t_end=3.0, seed=3)
    frac = compute_metrics(r)["hardware"]["dropped_fraction"]["follower"]
    sigma = np.sqrt(0.1 * 0.9 / 3001)
    assert abs(frac - 0.1) < 4 * sigma
    held = np.all(np.diff(r["q_meas"], axis=0) == 0, axis=1)
    assert held.mean() > 0.05  # the controllers held the last sample


def test_same_seed_same_result_and_seeds_differ(paper: Scenario) -> None:
    a = run_sensors(paper, noise_std=1e-4, jitter_s=2e-4, seed=7)
    b = run_sensors(paper, noise_std=1e-4, jitter_s=2e-4, seed=7)
    c = run_sensors(paper, noise_std=1e-4, jitter_s=2e-4, seed=8)
    assert np.array_equal(a["q"], b["q"]) and np.array_equal(a["q_meas"], b["q_meas"])
    assert not np.array_equal(a["q_meas"], c["q_meas"])
    noise = a["q_meas"] - a["q"]
    assert 0.5e-4 < float(np.std(noise)) < 2e-4


def test_velocity_from_encoder_differences(paper: Scenario) -> None:
    r = run_sensors(paper, counts_per_rev=131072, velocity="difference", velocity_filter_hz=100.0,
                    t_end=2.0)
    late = r.t > 0.5
    err = r["dq_meas"][late] - r["dq"][late]
    resolution = 2 * np.pi / 131072 / 1e-3  # one count per period: 0.048 rad/s
    assert r.status == "ok" and float(np.max(np.abs(err))) < resolution  # measured 0.021
    assert float(np.sqrt(np.mean(err**2))) < 0.25 * resolution  # the filter averages


def test_actuator_limits_are_never_exceeded(paper: Scenario) -> None:
    sc = dataclasses.replace(with_sim(paper, mode="sampled", t_end=1.0),
                             actuators=ActuatorSettings(torque_limit=[1500.0, 3000.0],
                                                        torque_rate_limit=2e5))
    r = armsync.simulate(sc)
    for key in ("tau", "tau_m"):
        assert np.all(np.abs(r[key]) <= np.array([1500.0, 3000.0]) + 1e-9)
        assert np.all(np.abs(np.diff(r[key], axis=0)) <= 2e5 * 1e-3 + 1e-9)
    sat = compute_metrics(r)["hardware"]["saturated_fraction"]
    assert sat["leader"] > 0 and sat["follower"] > 0
    assert np.any(np.abs(r["tau_cmd"]) > np.abs(r["tau"]) + 1.0)


def test_mujoco_instability_stops_with_a_clear_failure(
        paper: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to ./MUJOCO_LOG.TXT
    sc = dataclasses.replace(
        with_sim(paper, mode="sampled", t_end=1.0),
        leader_control=dataclasses.replace(paper.leader_control, K_p=1e9 * np.eye(2),
                                           K_d=1e6 * np.eye(2)),
        plant=PlantSettings(backend="mujoco", timestep=1e-3, integrator="Euler"))
    r = armsync.simulate(sc)
    assert r.status == "diverged" and r.failure is not None
    # the leader's stiff gains command a torque MuJoCo refuses at the first step (a NaN or
    # huge ctrl): the leader is named, MuJoCo's warning said, the run kept up to there
    assert r.failure.arm == "leader", r.failure
    assert r.failure.reason.startswith("MuJoCo warning mjWARN_") and \
        "on the leader arm" in r.failure.reason, r.failure
    assert r.failure.t_s < 0.01 and r.t[-1] < r.failure.t_s <= r.t[-1] + 1e-3  # measured 1 ms


def test_realistic_scenarios_run_and_report_hardware() -> None:
    for name in ("paper-mujoco", "paper-realistic"):
        r = armsync.simulate(with_sim(armsync.load_scenario(name), t_end=1.0))
        m = compute_metrics(r)
        assert r.status == "ok" and "hardware" in m
    assert "hardware" not in compute_metrics(armsync.simulate(with_sim(
        armsync.load_scenario("paper"), t_end=0.1)))


def test_hardware_settings_are_validated(paper: Scenario) -> None:
    with pytest.raises(ValueError, match="simulation.mode"):
        dataclasses.replace(paper, plant=PlantSettings(backend="mujoco"))
    with pytest.raises(ValueError, match="plant.timestep"):
        dataclasses.replace(with_sim(paper, mode="sampled"),
                            plant=PlantSettings(backend="mujoco", timestep=3e-4))
    with pytest.raises(ValueError, match="sensors.drop_probability"):
        SensorSettings(drop_probability=1.0)
    with pytest.raises(ValueError, match="sensors.counts_per_rev"):
        SensorSettings(counts_per_rev=-4)
    with pytest.raises(ValueError, match="actuators.torque_limit"):
        ActuatorSettings(torque_limit=-1.0)


def test_sensor_rate_above_the_controller_rate(paper: Scenario) -> None:
    """2 kHz sensors and a 0.5 ms delay: the controller at t_k sees the state of t_k - 0.5 ms."""
    r = run_sensors(paper, rate_hz=2000.0, delay_s=0.0005, t_end=1.0)
    true, meas = r["q_m"][:, 0], r["q_m_meas"][:, 0]
    mid = 0.5 * (true[1:] + true[:-1])
    step = np.abs(np.diff(true))
    late = (step > 1e-6) & (r.t[1:] > 0.1)  # after the start-up (curvature)
    # 0 ms or 1 ms of delay would put it half a step (ratio 0.5) from the midpoint
    assert np.max(np.abs(meas[1:] - mid)[late] / step[late]) < 0.1
    with pytest.raises(ValueError, match="sensors.rate_hz"):
        dataclasses.replace(with_sim(paper, mode="sampled"), sensors=SensorSettings(rate_hz=1500.0))
