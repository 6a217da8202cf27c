"""PinocchioArm's inertial parameters: Slotine–Li regressor, mass scaling, payload, friction."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armsync.models.friction import friction_vector
from armsync.models.pinocchio_arm import PinocchioArm
from tests.test_models import christoffel_C

#: The regressor and RNEA are two evaluations of the same model: round-off only
#: (measured <= 4e-15 relative on the UR5).
REGRESSOR_RTOL = 1e-9
#: Absolute floor for entries near zero, relative to the largest entry compared.
REGRESSOR_ATOL = 1e-9
#: Central finite-difference step [rad] and tolerance of quantities derived from it.
FD_STEP = 1e-6
FD_RTOL = 1e-6
#: Gravity of the default base frame [m/s^2].
G_VEC = np.array([0.0, 0.0, -9.81])
ARMATURE = np.array([0.2, 0.3, 0.25, 0.1, 0.1, 0.05])
FRICTION = np.array([5.0, 4.0, 3.0, 1.0, 0.5, 0.5])


def random_state(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    """``(q, dq, v, a)`` in the ranges of a fast motion."""
    return (rng.uniform(-2.5, 2.5, n), rng.uniform(-1.5, 1.5, n),
            rng.uniform(-1.5, 1.5, n), rng.uniform(-3.0, 3.0, n))


def assert_close(actual: np.ndarray, expected: np.ndarray, rtol: float, atol: float) -> None:
    np.testing.assert_allclose(actual, expected, rtol=rtol,
                               atol=atol * max(1.0, float(np.max(np.abs(expected)))))


@pytest.fixture(scope="module")
def ur5() -> PinocchioArm:
    return PinocchioArm("ur5", "tool0", joint_friction=list(FRICTION), armature=list(ARMATURE))


def test_regressor_at_v_equal_dq_is_inverse_dynamics(ur5: PinocchioArm) -> None:
    model, data = ur5.model, ur5.model.createData()
    theta = ur5.dynamic_parameters()
    assert theta.shape == (10 * ur5.n,)
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, dq, _, a = random_state(rng, ur5.n)
        Y, known = ur5.regressor(q, dq, dq, a)
        assert Y.shape == (ur5.n, 10 * ur5.n) and known.shape == (ur5.n,)
        tau = pin.rnea(model, data, q, dq, a) + ARMATURE * a + FRICTION * dq
        assert_close(Y @ theta + known, tau, REGRESSOR_RTOL, REGRESSOR_ATOL)


def test_regressor_has_the_christoffel_coriolis_matrix(ur5: PinocchioArm) -> None:
    theta, n = ur5.dynamic_parameters(), ur5.n
    zero = np.zeros(n)
    rng = np.random.default_rng(12)
    for _ in range(5):
        q, dq, v, a = random_state(rng, n)
        g = ur5.gravity(q)
        C_chr = np.column_stack([ur5.regressor(q, dq, e, zero)[0] @ theta - g
                                 for e in np.eye(n)])
        C_pin = ur5.coriolis_matrix(q, dq)
        # both sums are dM/dt
        assert_close(C_chr + C_chr.T, C_pin + C_pin.T, REGRESSOR_RTOL, REGRESSOR_ATOL)
        # the velocity part is linear in v and given by the same matrix
        Y, known = ur5.regressor(q, dq, v, zero)
        assert_close(Y @ theta + known - FRICTION * v - g, C_chr @ v, REGRESSOR_RTOL,
                     REGRESSOR_ATOL)
        # Christoffel symbols of M by finite differences, and the full Slotine-Li form
        assert_close(C_chr, christoffel_C(ur5, q, dq), FD_RTOL, FD_RTOL)
        Y, known = ur5.regressor(q, dq, v, a)
        expected = ur5.mass_matrix(q) @ a + C_chr @ v + FRICTION * v + g
        assert_close(Y @ theta + known, expected, REGRESSOR_RTOL, REGRESSOR_ATOL)


def test_uniform_mass_scale_scales_rigid_body_terms(ur5: PinocchioArm) -> None:
    heavy = PinocchioArm("ur5", "tool0", joint_friction=list(FRICTION),
                         armature=list(ARMATURE), mass_scale=1.2)
    assert_close(heavy.dynamic_parameters(), 1.2 * ur5.dynamic_parameters(), 1e-15, 0.0)
    rng = np.random.default_rng(13)
    for _ in range(5):
        q, dq, _, _ = random_state(rng, ur5.n)
        rigid, rigid_heavy = (arm.mass_matrix(q) - np.diag(ARMATURE) for arm in (ur5, heavy))
        assert_close(rigid_heavy, 1.2 * rigid, REGRESSOR_RTOL, REGRESSOR_ATOL)
        assert_close(heavy.gravity(q), 1.2 * ur5.gravity(q), REGRESSOR_RTOL, REGRESSOR_ATOL)
        assert_close(heavy.coriolis_matrix(q, dq), 1.2 * ur5.coriolis_matrix(q, dq),
                     REGRESSOR_RTOL, REGRESSOR_ATOL)


def test_mass_scale_per_joint_changes_only_that_body(ur5: PinocchioArm) -> None:
    arm = PinocchioArm("ur5", "tool0", mass_scale={"elbow_joint": 2.0})
    blocks = arm.dynamic_parameters().reshape(ur5.n, 10)
    base = ur5.dynamic_parameters().reshape(ur5.n, 10)
    elbow = ur5.model.getJointId("elbow_joint") - 1
    assert base[elbow, 0] > 0.0
    np.testing.assert_allclose(blocks[elbow], 2.0 * base[elbow], rtol=1e-15)
    others = [i for i in range(ur5.n) if i != elbow]
    np.testing.assert_array_equal(blocks[others], base[others])


def test_payload_point_mass_adds_jacobian_transpose_gravity(ur5: PinocchioArm) -> None:
    m = 1.7
    loaded = PinocchioArm("ur5", "tool0", joint_friction=list(FRICTION),
                          armature=list(ARMATURE), payload_mass=m)
    model, data = ur5.model, ur5.model.createData()
    fid = model.getFrameId("tool0", pin.FrameType.BODY)
    rng = np.random.default_rng(14)
    for _ in range(5):
        q = random_state(rng, ur5.n)[0]
        J_pos = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        expected = -J_pos.T @ (m * G_VEC)
        assert np.max(np.abs(expected)) > 1.0  # the payload's effect is not negligible here
        assert_close(loaded.gravity(q) - ur5.gravity(q), expected, REGRESSOR_RTOL,
                     REGRESSOR_ATOL)
        assert_close(loaded.mass_matrix(q) - ur5.mass_matrix(q), m * J_pos.T @ J_pos,
                     REGRESSOR_RTOL, REGRESSOR_ATOL)


def test_payload_with_offset_and_inertia(ur5: PinocchioArm) -> None:
    """Gravity from finite differences of the potential, inertia from the com Jacobian."""
    m, c, moments = 2.3, np.array([0.02, -0.01, 0.08]), np.array([0.01, 0.012, 0.015])
    loaded = PinocchioArm("ur5", "tool0", armature=list(ARMATURE), payload_mass=m,
                          payload_com=tuple(c), payload_inertia=tuple(moments))
    model, data = ur5.model, ur5.model.createData()
    fid = model.getFrameId("tool0", pin.FrameType.BODY)

    def potential(q: np.ndarray) -> float:
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[fid]
        return float(-m * G_VEC @ (placement.translation + placement.rotation @ c))

    rng = np.random.default_rng(15)
    for _ in range(3):
        q = random_state(rng, ur5.n)[0]
        grad = np.array([(potential(q + FD_STEP * e) - potential(q - FD_STEP * e))
                         / (2 * FD_STEP) for e in np.eye(ur5.n)])
        assert_close(loaded.gravity(q) - ur5.gravity(q), grad, FD_RTOL, FD_RTOL)
        J6 = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        R = data.oMf[fid].rotation
        J_com = J6[:3] - pin.skew(R @ c) @ J6[3:]
        I_world = R @ np.diag(moments) @ R.T
        expected = m * J_com.T @ J_com + J6[3:].T @ I_world @ J6[3:]
        assert_close(loaded.mass_matrix(q) - ur5.mass_matrix(q), expected, REGRESSOR_RTOL,
                     REGRESSOR_ATOL)


def test_friction_torque_is_the_shared_law_and_odd() -> None:
    F_c, F_s = np.array([1.0, 2.0, 0.5, 0.3, 0.2, 0.1]), np.array([1.5, 2.5, 0.8, 0.3, 0.4, 0.2])
    arm = PinocchioArm("ur5", "tool0", coulomb=list(F_c), stribeck=list(F_s),
                       stribeck_velocity=0.05, friction_smoothing=0.002)
    rng = np.random.default_rng(16)
    for _ in range(5):
        dq = rng.uniform(-0.2, 0.2, arm.n)
        tau = arm.friction_torque(dq)
        np.testing.assert_array_equal(tau, friction_vector(F_c, F_s, 0.05, 0.002, dq))
        np.testing.assert_array_equal(arm.friction_torque(-dq), -tau)
        assert np.all(tau * dq > 0.0)  # opposes motion once subtracted by the plant
    # stribeck=None: no peak, the Coulomb level at any speed well above the smoothing
    flat = PinocchioArm("ur5", "tool0", coulomb=0.7, stribeck_velocity=0.05)
    np.testing.assert_allclose(flat.friction_torque(np.full(6, 1.0)), 0.7, rtol=1e-12)
    assert np.all(PinocchioArm("ur5", "tool0").friction_torque(np.ones(6)) == 0.0)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"mass_scale": -1.2}, "mass_scale"),
    ({"mass_scale": 0.0}, "mass_scale"),
    ({"mass_scale": float("nan")}, "mass_scale"),
    ({"mass_scale": {"no_such_joint": 1.1}}, "mass_scale"),
    ({"mass_scale": {"elbow_joint": -1.0}}, "mass_scale"),
    ({"payload_mass": -0.5}, "payload_mass"),
    ({"payload_com": (0.0, 0.1)}, "payload_com"),
    ({"payload_inertia": (0.1, -0.1, 0.1)}, "payload_inertia"),
    ({"payload_inertia": (1.0, 0.1, 0.1)}, "payload_inertia"),
    ({"coulomb": -1.0}, "coulomb"),
    ({"stribeck": [1.0, 2.0]}, "stribeck"),
    ({"stribeck_velocity": -0.1}, "stribeck_velocity"),
    ({"friction_smoothing": float("inf")}, "friction_smoothing"),
])
def test_invalid_values_name_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=f"^{field}: ") as info:
        PinocchioArm("ur5", "tool0", **kwargs)  # type: ignore[arg-type]
    if "no_such_joint" in str(kwargs):
        assert "no_such_joint" in str(info.value)
