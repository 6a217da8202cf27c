"""The SO-101 leader model (models/urdf/so101.urdf): chain, limits, inertias, MuJoCo's import."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from armsync.models.mujoco_urdf import urdf_mujoco_model
from armsync.models.pinocchio_arm import PinocchioArm

SO101 = Path(str(files("armsync").joinpath("models", "urdf", "so101.urdf")))
#: LeRobot's SO-101 motors 1..5 (the gripper, motor 6, is not in the model).
LEROBOT_ORDER = ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll"]
#: Tip (gripper_frame_link) at q = 0 in SO-ARM100's so101_new_calib.urdf, computed with
#: Pinocchio from that file [m]; the model's joint origins are its numbers rounded to 0.1 mm.
PUBLISHED_TIP_AT_ZERO = np.array([0.39136, -0.00001, 0.22647])
#: Six rounded offsets of 0.05 mm at most add up to 0.3 mm.
ROUNDING_TOL = 5e-4
#: The inertias are written with 4 significant digits.
INERTIA_RTOL = 1e-3
#: The reach the brief asks of an SO-101 (about 0.4 m from the shoulder) [m].
REACH_BAND = (0.30, 0.50)
#: MuJoCo and Pinocchio evaluate the same rigid bodies: round-off only (measured 2e-16 on
#: the file as it is, 8e-16 through urdf_mujoco_model, relative to the largest entry).
ROUND_OFF = 1e-9
#: STS3215 stall torque at 12 V [N m] and no-load speed [rad/s] (the file's comment).
EFFORT, VELOCITY = 2.94, 4.71
STATES = 200


def model() -> pin.Model:
    return pin.buildModelFromUrdf(str(SO101))


def random_q(m: pin.Model, k: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(m.lowerPositionLimit, m.upperPositionLimit, size=(k, m.nq))


def test_chain_is_lerobots_five_joints() -> None:
    m = model()
    assert m.nq == m.nv == 5
    assert [m.names[j] for j in range(1, m.njoints)] == LEROBOT_ORDER
    assert m.existFrame("gripper_tip")
    lo, hi = m.lowerPositionLimit, m.upperPositionLimit
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)
    assert np.all(lo > -math.pi) and np.all(hi < math.pi)
    np.testing.assert_array_equal(m.effortLimit, np.full(5, EFFORT))
    np.testing.assert_array_equal(m.velocityLimit, np.full(5, VELOCITY))


def test_tip_at_zero_is_the_published_one() -> None:
    m = model()
    d = m.createData()
    pin.framesForwardKinematics(m, d, np.zeros(5))
    tip = d.oMf[m.getFrameId("gripper_tip")].translation
    assert np.max(np.abs(tip - PUBLISHED_TIP_AT_ZERO)) < ROUNDING_TOL


def test_reach_from_the_shoulder() -> None:
    """Largest distance of the tip from the shoulder_lift axis' origin over random q."""
    m = model()
    d = m.createData()
    fid = m.getFrameId("gripper_tip")
    reach = 0.0
    for q in random_q(m, 4000):
        pin.framesForwardKinematics(m, d, q)
        reach = max(reach, float(np.linalg.norm(d.oMf[fid].translation - d.oMi[2].translation)))
    assert REACH_BAND[0] < reach < REACH_BAND[1]  # measured 0.411 m


def test_mass_matrix_is_spd() -> None:
    m = model()
    d = m.createData()
    for q in random_q(m, STATES):
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        assert np.linalg.eigvalsh(M)[0] > 0.0


def attr(element: ET.Element, path: str, key: str) -> str:
    """Attribute ``key`` of the child ``path`` of ``element`` (which must have it)."""
    child = element.find(path)
    assert child is not None and child.get(key) is not None, f"no {path}@{key}"
    return str(child.get(key))


def test_each_inertia_is_its_box() -> None:
    """Every <inertial> is a solid box: the link's first <visual>, same origin, its mass."""
    links = [k for k in ET.parse(SO101).getroot().iter("link") if k.find("inertial") is not None]
    assert len(links) == 6
    for link in links:
        for key in ("xyz", "rpy"):
            assert attr(link, "inertial/origin", key) == attr(link, "visual/origin", key)
        mass = float(attr(link, "inertial/mass", "value"))
        a, b, c = map(float, attr(link, "visual/geometry/box", "size").split())
        box = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
        got = [float(attr(link, "inertial/inertia", k)) for k in ("ixx", "iyy", "izz")]
        np.testing.assert_allclose(got, box, rtol=INERTIA_RTOL, err_msg=link.get("name"))


def mujoco_terms(mj: mujoco.MjModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's ``M`` and ``g`` (bias at rest) at ``q``."""
    data = mujoco.MjData(mj)
    data.qpos[:] = q
    mujoco.mj_forward(mj, data)
    M = np.zeros((mj.nv, mj.nv))
    mujoco.mj_fullM(mj, data, M)
    return M, np.array(data.qfrc_bias)


def test_mujoco_imports_the_file_as_pinocchio_does() -> None:
    """The file as it is (primitive visuals, which MuJoCo's URDF import drops) in MuJoCo."""
    mj = mujoco.MjModel.from_xml_string(SO101.read_text())
    assert [mj.joint(i).name for i in range(mj.njnt)] == LEROBOT_ORDER
    m = model()
    np.testing.assert_allclose(mj.jnt_range, np.c_[m.lowerPositionLimit, m.upperPositionLimit],
                               rtol=1e-15)
    d = m.createData()
    for q in random_q(m, 5):
        M, g = mujoco_terms(mj, q)
        M_ref = pin.crba(m, d, q)
        M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
        assert np.max(np.abs(M - M_ref)) < ROUND_OFF * np.max(np.abs(M_ref))
        g_ref = pin.computeGeneralizedGravity(m, d, q)
        assert np.max(np.abs(g - g_ref)) < ROUND_OFF * np.max(np.abs(g_ref))


def test_armsyncs_mujoco_compiler_takes_it() -> None:
    """urdf_mujoco_model on a PinocchioArm of the file: pan and roll locked (3 joints)."""
    lock = {"shoulder_pan": 0.4, "wrist_roll": -1.0}
    arm = PinocchioArm(urdf=str(SO101), frame="gripper_tip", coordinates="planar-xyphi",
                       lock_joints=lock)
    mj = urdf_mujoco_model(arm, 5e-4, "RK4")
    assert [mj.joint(i).name for i in range(mj.njnt)] == LEROBOT_ORDER[1:4]
    np.testing.assert_array_equal(mj.actuator_ctrlrange, np.tile([-EFFORT, EFFORT], (3, 1)))
    for q in random_q(arm.model, 5):
        M, g = mujoco_terms(mj, q)
        M_ref, g_ref = arm.mass_matrix(q), arm.gravity(q)
        assert np.max(np.abs(M - M_ref)) < ROUND_OFF * np.max(np.abs(M_ref))
        assert np.max(np.abs(g - g_ref)) < ROUND_OFF * np.max(np.abs(g_ref))
