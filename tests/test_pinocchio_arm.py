"""PinocchioArm: URDF arms, analytical Jacobians, operational-space dynamics, cross-check."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from armsync.models import Planar2
from armsync.models.opspace import joint_acceleration, opspace_terms
from armsync.models.pinocchio_arm import (
    PinocchioArm,
    matrix_from_zyx,
    zyx_from_matrix,
)

#: Central finite-difference step and tolerance (relative to the matrix scale).
FD_STEP = 1e-6
FD_RTOL = 1e-6
#: Planar2 and Pinocchio evaluate the same rigid-body model; round-off only.
CROSS_CHECK_TOL = 1e-9


def planar2_urdf(p: Planar2) -> str:
    """The paper's two-link arm as URDF: links along x, joints about z, motor 2 on link 1."""
    def link(name: str, mass: float, x: float, izz: float) -> str:
        return (f'<link name="{name}"><inertial><origin xyz="{x} 0 0"/><mass value="{mass}"/>'
                f'<inertia ixx="1" iyy="1" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>'
                "</link>")
    return ('<robot name="planar2"><link name="base"/>'
            + link("link1", p.m_l1, p.l1, p.I_l1) + link("link2", p.m_l2, p.l2, p.I_l2)
            + link("motor2", p.m_m2, 0.0, p.I_m2) + '<link name="tip"/>'
            '<joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>'
            '<axis xyz="0 0 1"/><limit effort="1e9" velocity="1e9" lower="-7" upper="7"/></joint>'
            f'<joint name="m2" type="fixed"><parent link="link1"/><child link="motor2"/>'
            f'<origin xyz="{p.a1} 0 0"/></joint>'
            f'<joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>'
            f'<origin xyz="{p.a1} 0 0"/><axis xyz="0 0 1"/>'
            '<limit effort="1e9" velocity="1e9" lower="-7" upper="7"/></joint>'
            f'<joint name="t" type="fixed"><parent link="link2"/><child link="tip"/>'
            f'<origin xyz="{p.a2} 0 0"/></joint></robot>')


def states(seed: int, n: int, count: int = 20) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-2.5, 2.5, n), rng.uniform(-1.5, 1.5, n)) for _ in range(count)]


@pytest.fixture(scope="module")
def ur5() -> PinocchioArm:
    return PinocchioArm("ur5", "tool0", joint_friction=5.0, armature=0.2,
                        orientation_reference=(0.3, 0.2, -0.4))


def test_planar_pinocchio_arm_matches_planar2(tmp_path: Path) -> None:
    """Rotor terms aside (I_m = 0: Pinocchio's armature is diagonal only)."""
    p = Planar2(I_m1=0.0, I_m2=0.0, drive="torque")
    path = tmp_path / "planar2.urdf"
    path.write_text(planar2_urdf(p))
    arm = PinocchioArm(str(path), "tip", coordinates="planar-xy", base_gravity=(0, -9.81, 0),
                       joint_friction=list(p.joint_friction()))
    for q, dq in states(1, 2):
        for name in ("fk", "jacobian", "mass_matrix", "gravity"):  # measured <= 3e-13
            assert np.allclose(getattr(arm, name)(q), getattr(p, name)(q), rtol=0,
                               atol=CROSS_CHECK_TOL), name
        assert np.allclose(arm.jacobian_dot(q, dq), p.jacobian_dot(q, dq), rtol=0,
                           atol=CROSS_CHECK_TOL)
        assert np.allclose(arm.coriolis_matrix(q, dq), p.coriolis_matrix(q, dq), rtol=0,
                           atol=CROSS_CHECK_TOL)
        assert np.allclose(arm.friction_matrix(q), p.friction_matrix(q))


def test_rotor_terms_are_what_pinocchio_cannot_represent(tmp_path: Path) -> None:
    p = Planar2()
    path = tmp_path / "planar2.urdf"
    path.write_text(planar2_urdf(Planar2(I_m1=0.0, I_m2=0.0)))
    arm = PinocchioArm(str(path), "tip", coordinates="planar-xy", base_gravity=(0, -9.81, 0),
                       armature=[p.k_r1**2 * p.I_m1, p.k_r2**2 * p.I_m2])
    q = np.array([0.3, 1.1])
    diff = p.mass_matrix(q) - arm.mass_matrix(q)
    # what is left: I_m2 turning with link 1 (b11) and the coupling k_r2 I_m2 (b12)
    assert np.allclose(diff, [[p.I_m2, p.k_r2 * p.I_m2], [p.k_r2 * p.I_m2, 0.0]], atol=1e-12)


def test_zyx_round_trip() -> None:
    rng = np.random.default_rng(2)
    for _ in range(50):
        phi = rng.uniform([-3, -1.4, -3], [3, 1.4, 3])
        assert np.allclose(zyx_from_matrix(matrix_from_zyx(phi)), phi, atol=1e-12)


def test_ur5_analytical_jacobian_and_derivative(ur5: PinocchioArm) -> None:
    for q, dq in states(3, 6):
        if ur5.singularity_measure(q) < 0.05:
            continue
        J = ur5.jacobian(q)
        J_fd = np.column_stack([(ur5.fk(q + FD_STEP * e) - ur5.fk(q - FD_STEP * e))
                                / (2 * FD_STEP) for e in np.eye(6)])
        assert np.max(np.abs(J - J_fd)) < FD_RTOL * max(1.0, np.max(np.abs(J)))
        dJ_fd = (ur5.jacobian(q + FD_STEP * dq) - ur5.jacobian(q - FD_STEP * dq)) / (2 * FD_STEP)
        assert np.max(np.abs(ur5.jacobian_dot(q, dq) - dJ_fd)) < FD_RTOL * max(
            1.0, np.max(np.abs(dJ_fd)))


def test_ur5_model_properties(ur5: PinocchioArm) -> None:
    for q, dq in states(4, 6):
        M = ur5.mass_matrix(q)
        assert np.allclose(M, M.T, atol=1e-12) and np.min(np.linalg.eigvalsh(M)) > 0
        dM = (ur5.mass_matrix(q + FD_STEP * dq) - ur5.mass_matrix(q - FD_STEP * dq)) / (
            2 * FD_STEP)
        N = dM - 2 * ur5.coriolis_matrix(q, dq)
        assert np.max(np.abs(N + N.T)) < FD_RTOL * max(1.0, np.max(np.abs(dM)))


def test_ur5_opspace_dynamics_equal_joint_space(ur5: PinocchioArm) -> None:
    """At random non-singular states, ddx = J ddq + dJ dq from both formulations."""
    rng = np.random.default_rng(5)
    checked = 0
    for q, dq in states(6, 6):
        if ur5.singularity_measure(q) < 0.05:
            continue
        tau = rng.uniform(-20, 20, 6)
        ddq = joint_acceleration(ur5, q, dq, tau)
        ddx_joint = ur5.jacobian(q) @ ddq + ur5.jacobian_dot(q, dq) @ dq
        op = opspace_terms(ur5, q, dq)
        tau_x = np.linalg.solve(op.J.T, tau)
        ddx_op = np.linalg.solve(op.M_x, tau_x - op.C_x @ op.dx - op.F_x @ op.dx - op.g_x)
        assert np.allclose(ddx_op, ddx_joint, rtol=1e-7, atol=1e-7 * np.max(np.abs(ddx_joint)))
        checked += 1
    assert checked >= 10


def test_terms_agree_with_pinocchio_called_directly(ur5: PinocchioArm) -> None:
    model = ur5.model
    data = model.createData()
    q, dq = states(7, 6, 1)[0]
    assert np.allclose(ur5.mass_matrix(q) - 0.2 * np.eye(6), pin.crba(model, data, q))
    assert np.allclose(ur5.gravity(q), pin.rnea(model, data, q, np.zeros(6), np.zeros(6)))
    nle = pin.nonLinearEffects(model, data, q, dq)
    assert np.allclose(ur5.coriolis_matrix(q, dq) @ dq + ur5.gravity(q), nle)


def test_inverse_kinematics_and_rejections(ur5: PinocchioArm) -> None:
    q = np.array([0.2, -1.2, 1.5, -1.8, -1.5, 0.3])
    x = ur5.fk(q)
    q_ik = PinocchioArm("ur5", "tool0", q_seed=tuple(q + 0.1),
                        orientation_reference=(0.3, 0.2, -0.4)).inverse_kinematics(x)
    assert np.allclose(ur5.fk(q_ik), x, atol=1e-10)
    assert not ur5.reaches(np.array([3.0, 0, 0, 0, 0, 0]))
    assert (PinocchioArm("z1", "gripperStator").n, PinocchioArm("z1", "gripperStator").m) \
        == (7, 6)  # the gripper joint unlocked: a redundant arm
    with pytest.raises(ValueError, match=r"5 joints .* 6 coordinates .*drop 1"):
        PinocchioArm("so101", "gripper_frame_link", lock_joints={"gripper": 0.0})
    z1 = PinocchioArm("z1", "gripperStator", lock_joints={"jointGripper": 0.0})
    assert z1.n == 6
    with pytest.raises(ValueError, match="frame"):
        PinocchioArm("ur5", "no_such_frame")
    with pytest.raises(ValueError, match="urdf"):
        PinocchioArm("no_such_robot", "tool0")
