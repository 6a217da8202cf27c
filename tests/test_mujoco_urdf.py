"""MuJoCo plant of URDF arms: MuJoCo's URDF import against Pinocchio, limits, a follower run."""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np
import pytest

import armsync
from armsync.config import Scenario
from armsync.config.files import load_scenario
from armsync.config.hardware import ActuatorSettings, PlantSettings
from armsync.engines.plants import MujocoPlant, OdePlant, make_plant
from armsync.errors import InputError
from armsync.models.base import Array
from armsync.models.mujoco_urdf import urdf_mujoco_model
from armsync.models.pinocchio_arm import PinocchioArm

#: MuJoCo and Pinocchio evaluate the same rigid bodies; measured 1.8e-15 (relative to the
#: largest entry) on M, C dq + g and g at 20 states for each arm.
ROUND_OFF = 1e-12
STATES = 20

ARMS: dict[str, dict[str, Any]] = {
    "ur5": {"urdf": "ur5", "frame": "tool0"},
    # the gripper locked away from zero: its body is turned by the locked angle
    "z1": {"urdf": "z1", "frame": "gripperStator", "lock_joints": {"jointGripper": -0.7}},
    # Pinocchio's scaled inertias and payload written into the compiled model
    "ur5-scaled-payload": {"urdf": "ur5", "frame": "tool0",
                           "mass_scale": {"elbow_joint": 1.3, "wrist_2_joint": 0.8},
                           "payload_mass": 2.0, "payload_com": (0.01, 0.02, 0.05),
                           "payload_inertia": (0.01, 0.02, 0.02)},
}


def arm_of(key: str, **extra: Any) -> PinocchioArm:
    friction = [1.0, 2.0, 3.0, 1.5, 0.5, 0.25] if key.startswith("ur5") else 2.0
    settings = {"joint_friction": friction, "armature": 0.1, "base_gravity": (0.3, -0.2, -9.81)}
    return PinocchioArm(**{**settings, **ARMS[key], **extra})


def terms(model: Any, q: Array, dq: Array) -> tuple[Array, Array]:
    """MuJoCo's ``(M, C dq + g)`` at ``(q, dq)``."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q, dq
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M, np.array(data.qfrc_bias)


def worst(arm: PinocchioArm, model: Any) -> tuple[float, float, float]:
    """Largest relative differences on M, C dq + g and g over random states within limits."""
    rng = np.random.default_rng(7)
    lo, hi = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    out = np.zeros(3)
    for _ in range(STATES):
        q, dq = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, arm.n)
        M, bias = terms(model, q, dq)
        _, grav = terms(model, q, np.zeros(arm.n))
        ref = (arm.mass_matrix(q), arm.coriolis_matrix(q, dq) @ dq + arm.gravity(q), arm.gravity(q))
        for i, (a, b) in enumerate(zip((M, bias, grav), ref, strict=True)):
            out[i] = max(out[i], float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    return float(out[0]), float(out[1]), float(out[2])


@pytest.mark.parametrize("key", list(ARMS))
def test_mass_matrix_bias_and_gravity_match_pinocchio(key: str) -> None:
    arm = arm_of(key)
    e_M, e_bias, e_g = worst(arm, urdf_mujoco_model(arm, 5e-4, "RK4"))
    assert e_M < ROUND_OFF and e_bias < ROUND_OFF and e_g < ROUND_OFF


def test_the_check_sees_a_wrong_lock_and_a_missing_scale() -> None:
    """The same check fails for a model built with other settings than Pinocchio's."""
    z1 = arm_of("z1")
    other = urdf_mujoco_model(arm_of("z1", lock_joints={"jointGripper": 0.0}), 5e-4, "RK4")
    assert worst(z1, other)[0] > 1e-3  # measured 5.6e-3
    scaled = arm_of("ur5-scaled-payload")
    plain = urdf_mujoco_model(arm_of("ur5"), 5e-4, "RK4")
    assert min(worst(scaled, plain)) > 0.1  # measured 0.31


def test_scenario_settings_reach_the_model() -> None:
    arm = arm_of("ur5", coulomb=0.4)
    m = urdf_mujoco_model(arm, 2.5e-4, "implicitfast")
    assert m.opt.timestep == 2.5e-4 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    np.testing.assert_array_equal(m.opt.gravity, [0.3, -0.2, -9.81])
    np.testing.assert_array_equal(m.dof_damping, [1.0, 2.0, 3.0, 1.5, 0.5, 0.25])
    np.testing.assert_array_equal(m.dof_armature, np.full(6, 0.1))
    np.testing.assert_array_equal(m.dof_frictionloss, np.full(6, 0.4))
    np.testing.assert_allclose(m.jnt_range[:, 0], arm.model.lowerPositionLimit, rtol=1e-15)
    np.testing.assert_allclose(m.jnt_range[:, 1], arm.model.upperPositionLimit, rtol=1e-15)
    assert m.jnt_limited.all() and m.ngeom == 0
    effort = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])  # ur5_robot.urdf <limit effort>
    np.testing.assert_array_equal(m.actuator_ctrlrange, np.c_[-effort, effort])
    np.testing.assert_array_equal(m.actuator_forcerange, np.c_[-effort, effort])


def test_a_torque_above_effort_is_clipped() -> None:
    arm = arm_of("ur5")
    q0, dq0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0]), np.zeros(6)
    effort = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
    plants = [make_plant(arm, q0, dq0, backend="mujoco", timestep=5e-4, integrator="RK4",
                         substeps=2, name="follower") for _ in range(3)]
    for plant, tau in zip(plants, (10 * effort, effort, 0.5 * effort), strict=True):
        plant.step(tau, 0.05)
    assert isinstance(plants[0], MujocoPlant)
    np.testing.assert_array_equal(plants[0].q, plants[1].q)  # 10x effort acts as effort
    assert np.max(np.abs(plants[2].q - plants[1].q)) > 1e-3  # and effort itself acts


def test_a_joint_stops_at_its_range() -> None:
    """Z1 joint 3 (range [-2.88, 0]) pushed up at full effort: MuJoCo stops it, the ODE not."""
    arm = arm_of("z1", base_gravity=(0.0, 0.0, 0.0), joint_friction=0.0)
    q0 = np.array([0.0, 1.0, -0.2, 0.0, 0.0, 0.0])
    tau = np.array([0.0, 0.0, 30.0, 0.0, 0.0, 0.0])
    mj = make_plant(arm, q0, np.zeros(6), backend="mujoco", timestep=5e-4, integrator="RK4",
                    substeps=2, name="follower")
    ode = OdePlant(arm, q0, np.zeros(6), substeps=2)
    peak = -np.inf
    for _ in range(500):  # 0.5 s
        mj.step(tau, 1e-3)
        ode.step(tau, 1e-3)
        peak = max(peak, float(mj.q[2]))
    assert peak < 0.1 and abs(mj.q[2]) < 0.02  # at the stop (measured: peak 0.045, end 0.0019)
    assert ode.q[2] > 1.0  # no stop in the ODE plant


def test_a_stribeck_peak_is_refused() -> None:
    sc = load_scenario("ur5-to-ur10")
    follower = dataclasses.replace(sc.follower, coulomb=1.0, stribeck=2.0,
                                   stribeck_velocity=0.1)
    with pytest.raises(ValueError, match=r"follower\.stribeck: MuJoCo's frictionloss"):
        dataclasses.replace(sc, follower=follower, plant=PlantSettings(backend="mujoco"),
                            simulation=dataclasses.replace(sc.simulation, mode="sampled"))


def test_an_arm_that_is_neither_two_link_nor_urdf_is_an_input_error() -> None:
    with pytest.raises(InputError, match="generated for two-link and URDF arms, not object"):
        make_plant(object(), np.zeros(1), np.zeros(1), backend="mujoco",  # type: ignore[arg-type]
                   timestep=5e-4, integrator="RK4", substeps=1, name="follower")


@pytest.fixture(scope="module")
def short_runs() -> dict[str, armsync.Result]:
    """ur5-to-ur10, 0.3 s sampled at 1 kHz, on the ODE plant and on MuJoCo (RK4 and Euler)."""
    sc: Scenario = load_scenario("ur5-to-ur10")
    sim = dataclasses.replace(sc.simulation, mode="sampled", t_end=0.3, backend="numpy")
    # a torque limit makes both runs take the realistic engine, so only the plant differs
    base = dataclasses.replace(sc, simulation=sim,
                               actuators=ActuatorSettings(torque_limit=1000.0))
    return {name: armsync.simulate(dataclasses.replace(base, plant=plant)) for name, plant in (
        ("ode", PlantSettings()), ("mujoco", PlantSettings(backend="mujoco")),
        ("euler", PlantSettings(backend="mujoco", integrator="Euler")))}


def test_the_follower_runs_in_mujoco_as_on_the_ode_plant(short_runs: dict[str, Any]) -> None:
    ode, mj, euler = short_runs["ode"], short_runs["mujoco"], short_runs["euler"]
    assert ode.status == mj.status == euler.status == "ok"
    # same rigid bodies, the same RK4 steps of 0.5 ms: round-off (measured 1e-13 over 2 s)
    assert np.max(np.abs(mj["x"] - ode["x"])) < 1e-9
    assert np.max(np.abs(mj["x_m"] - ode["x_m"])) < 1e-9
    # and MuJoCo does integrate: its Euler integrator gives another (close) trajectory
    assert 1e-9 < np.max(np.abs(euler["x"] - ode["x"])) < 1e-3
