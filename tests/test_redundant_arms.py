"""Arms with n != m (issue 15): coordinate choices, the laws of a redundant arm, the runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.control.virtual import virtual_law, virtual_posture
from armsync.live.controller import SyncController
from armsync.models.opspace import (
    joint_acceleration,
    nullspace_torque,
    opspace_from_joint,
    task_inverse,
)
from armsync.models.pinocchio_arm import PinocchioArm
from tests.conftest import with_sim

RNG = np.random.default_rng(7)
PANDA_LOCK = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


@pytest.fixture(scope="module")
def panda() -> PinocchioArm:
    return PinocchioArm("panda", "panda_hand_tcp", lock_joints=PANDA_LOCK,
                        q_seed=(0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
                        orientation_reference=(0.0, 0.0, np.pi), armature=0.1)


def test_component_lists_are_rows_of_the_pose() -> None:
    pose = PinocchioArm("ur5", "tool0")
    q, dq = RNG.uniform(-1.5, 1.5, 6), RNG.normal(size=6)
    for coords, rows in ((["x", "y", "z", "pitch"], [0, 1, 2, 4]), ("position", [0, 1, 2]),
                         ("position-yaw", [0, 1, 2, 3]), (["y", "z", "roll"], [1, 2, 5])):
        arm = PinocchioArm("ur5", "tool0", coords)
        assert arm.m == len(rows) and arm.n == 6
        assert np.allclose(arm.fk(q), pose.fk(q)[rows], atol=1e-14)
        assert np.allclose(arm.jacobian(q), pose.jacobian(q)[rows], atol=1e-12)
        assert np.allclose(arm.jacobian_dot(q, dq), pose.jacobian_dot(q, dq)[rows], atol=1e-12)
        h = 1e-6  # dJ is the time derivative of J along dq
        fd = (arm.jacobian(q + h * dq) - arm.jacobian(q - h * dq)) / (2 * h)
        assert np.allclose(arm.jacobian_dot(q, dq), fd, atol=1e-6)
    with pytest.raises(ValueError, match="order"):
        PinocchioArm("ur5", "tool0", ["z", "x"])
    with pytest.raises(ValueError, match="unknown component 'w'"):
        PinocchioArm("ur5", "tool0", ["x", "w"])


def test_dynamically_consistent_inverse_and_null_space(panda: PinocchioArm) -> None:
    q, dq = panda.inverse_kinematics(panda.fk(np.asarray(panda.q_seed))), RNG.normal(size=7)
    J, M = panda.jacobian(q), panda.mass_matrix(q)
    J_bar = task_inverse(J, M, 0.0)
    assert J.shape == (6, 7)
    assert np.allclose(J @ J_bar, np.eye(6), atol=1e-10)
    M_x, *_ = opspace_from_joint(M, panda.coriolis_matrix(q, dq), panda.friction_matrix(q),
                                 panda.gravity(q), J, panda.jacobian_dot(q, dq))
    assert np.allclose(M_x, np.linalg.inv(J @ np.linalg.solve(M, J.T)), rtol=1e-9)
    # a null-space torque gives no operational acceleration: J M^-1 (I - J^T Jbar^T) tau_0 = 0
    tau_0 = RNG.normal(size=7) * 10
    tau_n = nullspace_torque(J, J_bar, tau_0)
    assert np.linalg.norm(J @ np.linalg.solve(M, tau_n)) < 1e-10 * np.linalg.norm(tau_0)
    assert np.linalg.norm(tau_n) > 0.1 * np.linalg.norm(tau_0)  # and it is not zero
    # through the forward dynamics too, at rest
    zero = np.zeros(7)
    a0 = joint_acceleration(panda, q, zero, panda.gravity(q))
    a1 = joint_acceleration(panda, q, zero, panda.gravity(q) + tau_n)
    assert np.linalg.norm(J @ (a1 - a0)) < 1e-9


def test_redundant_virtual_manipulator_least_norm_and_posture() -> None:
    so101 = PinocchioArm("so101", "gripper_frame_link", "position", lock_joints={"gripper": 0.0})
    q_v = np.array([0.1, -0.3, 0.4, 0.2, 0.1])
    J = so101.jacobian(q_v)
    x_m = so101.fk(q_v) + np.array([0.01, -0.02, 0.005])
    L1, L2 = 2.0 * np.eye(3), np.eye(3)
    dq_v, dz, dx_v, e_v = virtual_law(so101.fk(q_v), J, x_m, np.zeros(3), L1, L2, 0.0, 1e-6)
    assert np.allclose(J @ dq_v, dx_v, atol=1e-8)  # (19) through (6), undamped limit
    assert np.allclose(dq_v, np.linalg.pinv(J) @ dx_v, atol=1e-8)  # the least-norm rate
    q_m = q_v + np.array([0.2, 0.0, -0.1, 0.1, 0.3])
    r = virtual_posture(J, q_v, q_m, 1e-6, 5.0)
    assert np.allclose(J @ r, 0.0, atol=1e-8)  # no operational motion
    assert r @ (q_m - q_v) > 0.0  # towards the leader's configuration
    with pytest.raises(ValueError, match="5 joints .* 6 coordinates"):
        PinocchioArm("so101", "gripper_frame_link", lock_joints={"gripper": 0.0})


def test_ur5_to_panda_synchronizes_and_its_null_space_stays_bounded() -> None:
    sc = with_sim(armsync.load_scenario("ur5-to-panda"), t_end=4.0)
    r = armsync.simulate(sc)
    assert r.status == "ok"
    assert r["q"].shape[1] == 7 and r["x"].shape[1] == 6 and r["q_m"].shape[1] == 6
    assert r["tau"].shape[1] == 7 and np.all(np.isfinite(r["tau"]))
    e = np.linalg.norm(r["x"][:, :3] - r["x_v"][:, :3], axis=1)
    assert e[0] > 0.03 and e[-1] < 1e-3  # the follower reaches the virtual manipulator
    m = armsync.compute_metrics(r)["nullspace"]
    assert m["speed_rad_s"]["at_end"] < 0.05
    assert m["posture_deviation_rad"]["peak"] < 2.0
    # the embeddable controller gives the engine's torque at a sample (one law)
    ctl = SyncController(sc)
    k = 0
    tau = ctl.law_step(float(r.t[k]), r["q_m"][k], r["q"][k], r["dq"][k])
    assert np.allclose(tau, r["tau"][k], rtol=1e-12, atol=1e-12)
    assert ctl.last["x"].shape == (6,) and ctl.last["tau"].shape == (7,)


def test_so101_recorded_leader_drives_the_ur5() -> None:
    sc = with_sim(armsync.load_scenario("so101-to-ur5"), t_end=3.0)
    assert (sc.leader.n, sc.leader.m, sc.follower.n, sc.follower.m) == (5, 3, 6, 3)
    r = armsync.simulate(sc)
    assert r.status == "ok"
    est = np.linalg.norm(r["x_v"] - r["x_m"], axis=1)
    assert est[-1] < 0.05  # the estimate follows a leader moving at up to ~0.5 m/s
    assert np.all(np.isfinite(r["q_v"])) and r["q_v"].shape[1] == 5
    # the copy starts on the leader's configuration (IK from q_m(0)) and stays near it
    gap = np.linalg.norm(r["q_v"] - r["q_m"], axis=1)
    assert gap[0] < 1e-3 and np.max(gap) < 0.4


def test_the_task_space_closed_loop_of_a_redundant_follower_is_the_papers(
        panda: PinocchioArm) -> None:
    """With the null-space coupling added: M_x (ddx - ddy') + (C_x + F_x + K_d) s + K_p e = 0."""
    from armsync.control.follower import nullspace_completion
    from armsync.control.params import follower_params
    from armsync.control.sync import sync_law

    sc = armsync.load_scenario("ur5-to-panda")
    P = follower_params(sc)[0]
    arm = sc.follower
    q = arm.inverse_kinematics(np.asarray(sc.initial.x)) + RNG.normal(scale=0.05, size=7)
    dq = RNG.normal(scale=0.5, size=7)  # with a null-space velocity
    q_v = sc.leader.inverse_kinematics(np.asarray(sc.initial.x_v))
    x_m, x_v, J_v = sc.leader.fk(q_v) + 0.01, sc.leader.fk(q_v), sc.leader.jacobian(q_v)
    x, J, dJ, M, C, F, g = arm.terms(q, dq)
    M_x, C_x, F_x, g_x, J_bar = opspace_from_joint(M, C, F, g, J, dJ)
    z = np.full(6, 0.01)
    tau, _, _, _, _, e, s, _, ddy = sync_law(P, q_v, z, x_m, x_v, J_v, x, J @ dq, J, M_x, C_x,
                                             F_x, g_x, np.zeros(6))
    tau = nullspace_completion(P, tau, J, J_bar, dJ, M_x, C, F, q, dq, g)
    ddq = joint_acceleration(arm, q, dq, tau)
    ddx = J @ ddq + dJ @ dq
    resid = M_x @ (ddx - ddy) + (C_x + F_x) @ s + P["K_d"] @ s + P["K_p"] @ e
    assert np.linalg.norm(resid) < 1e-8 * np.linalg.norm(tau)
    v_N = dq - J_bar @ (J @ dq)
    assert np.linalg.norm(v_N) > 0.1  # the case the coupling term is for


@pytest.mark.parametrize(("text", "field"), [
    ('[follower_control]\nlaw = "adaptive"\n[simulation]\nmode = "sampled"\n',
     "follower_control.law: 'adaptive' covers followers"),
    ('[safety]\ndls_threshold = 0.01\n', "safety.dls_threshold"),
    ('[follower]\ncoordinates = "position"\n', "follower.coordinates: 3 operational"),
    ('[follower_control.nullspace]\nposture = [0.0, 0.1]\n',
     "follower_control.nullspace.posture: expected 7"),
    ('[follower_control.nullspace]\nK = -1.0\n', "follower_control.nullspace.K"),
    ('[follower_control.nullspace]\nstiffness = 1.0\n', "follower_control.nullspace.stiffness"),
])
def test_bad_n_ne_m_scenarios_name_the_field(tmp_path: Path, text: str, field: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('base = "ur5-to-panda"\n' + text)
    with pytest.raises(ValueError) as info:
        armsync.load_scenario(path)
    assert str(info.value).startswith(field), str(info.value)


def test_a_simulated_redundant_leader_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('base = "ur5-to-panda"\n[leader]\nurdf = "panda"\nframe = "panda_hand_tcp"\n'
                    'lock_joints = {panda_finger_joint1 = 0.0, panda_finger_joint2 = 0.0}\n'
                    'q_seed = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]\n')
    with pytest.raises(ValueError, match="leader.coordinates: a simulated leader needs"):
        armsync.load_scenario(path)


def test_teleop_runs_an_so101_lerobot_dataset_not_in_the_repository(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from armsync.cli import main
    from armsync.recording.lerobot import write_synthetic

    root = write_synthetic(tmp_path / "so101", version="v2.1", episodes=2, fps=50, seconds=2.0)
    out = tmp_path / "out"
    argv = ["teleop", str(root), "--leader", "so101", "--follower", "ur5", "--episode", "1",
            "--norm-mode", "degrees", "--units", "deg", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "ok" and abs(m["t_end_s"] - 1.98) < 1e-9
    assert m["errors"]["estimate"]["position"]["at_end"] < 0.05
    assert len(m["max_abs_joint_torque_Nm"]["follower"]) == 6 and "nullspace" in m
    # a frame far outside the SO-101's joint limits: exit 2 naming the file, row and column
    import pyarrow as pa
    import pyarrow.parquet as pq

    data = next((root / "data").rglob("episode_000001.parquet"))
    table = pq.read_table(data).to_pydict()
    table["observation.state"][7] = [400.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    pq.write_table(pa.table(table, schema=pq.read_schema(data)), data)
    capsys.readouterr()
    assert main([*argv[:-3], "--out", str(tmp_path / "bad"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "so101: row 8, column 'shoulder_pan': 6.98132 rad" in err, err


def test_a_map_needs_x_y_positions_and_the_rn_observer_a_square_leader(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    base = 'base = "so101-to-ur5"\n'
    path.write_text(base + '[follower_control]\nvelocity_source = "rodriguez-nijmeijer"\n')
    with pytest.raises(ValueError, match="velocity_source: 'rodriguez-nijmeijer' needs a leader"):
        armsync.load_scenario(path)
    xz = '[leader]\ncoordinates = ["x", "z"]\n[follower]\ncoordinates = ["x", "z"]\n'
    path.write_text(base + xz + "[initial]\nx_v = [0.2776, -0.0215]\nx = [0.45, 0.40]\n"
                    "[mapping]\nscale = 1.0\n")
    with pytest.raises(ValueError, match=r"mapping: scales and rotates the positions x, y"):
        armsync.load_scenario(path)
