"""armsync.models.chain: compiled rigid-body algorithms equal Pinocchio's, to 1e-12.

Every function is exercised through a small ``numba.njit`` wrapper (the compiled code),
on the arms of the built-in URDF scenarios, an arm with scaled masses and a payload,
and a hand-built tree with unaligned revolute and prismatic joints, armature and an
oblique gravity. Pinocchio is the oracle.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import pinocchio as pin
import pytest

from armsync.models import chain as kc
from armsync.models.chain import Chain, chain_of
from armsync.models.pinocchio_arm import PinocchioArm
from tests.chain_models import loaded_arm, scenario_arm, tree_model

#: Agreement with Pinocchio, relative to the largest entry (absolute for O(1) values).
TOL = 1e-12
#: Samples per model.
SAMPLES = 20
#: Fourth-order central difference of M along dq: step and tolerance (relative).
FD_STEP = 1e-3
FD_TOL = 1e-9

SCENARIOS = ("ur5-to-ur10", "ur5-to-panda", "so101-to-ur5", "z1-to-ur5")


# -- compiled wrappers: the tests run the numba-compiled code -----------------------------
@numba.njit
def c_placement(ch, q):  # noqa: ANN001, ANN201
    return kc.frame_placement(ch, q)


@numba.njit
def c_jacobian(ch, q):  # noqa: ANN001, ANN201
    return kc.frame_jacobian(ch, q)


@numba.njit
def c_frame_terms(ch, q, dq):  # noqa: ANN001, ANN201
    return kc.frame_terms(ch, q, dq)


@numba.njit
def c_mass(ch, q):  # noqa: ANN001, ANN201
    return kc.mass_matrix(ch, q)


@numba.njit
def c_coriolis(ch, q, dq):  # noqa: ANN001, ANN201
    return kc.coriolis_matrix(ch, q, dq)


@numba.njit
def c_gravity(ch, q):  # noqa: ANN001, ANN201
    return kc.gravity(ch, q)


@numba.njit
def c_nle(ch, q, dq):  # noqa: ANN001, ANN201
    return kc.nonlinear_effects(ch, q, dq)


@numba.njit
def c_rnea(ch, q, dq, ddq):  # noqa: ANN001, ANN201
    return kc.rnea(ch, q, dq, ddq)


@numba.njit
def c_all(ch, q, dq):  # noqa: ANN001, ANN201
    return kc.all_terms(ch, q, dq)


@numba.njit
def c_fd(ch, q, dq):  # noqa: ANN001, ANN201
    return kc.forward_dynamics_terms(ch, q, dq)


@numba.njit
def c_chain_sizes(ch):  # noqa: ANN001, ANN201
    """A compiled function taking a Chain and reading its fields."""
    return ch.parent.shape[0], ch.frame_joint[0], ch.mass.sum() + ch.gravity[2]


# -- models -----------------------------------------------------------------------------
def hand_model() -> Any:
    """:func:`tests.chain_models.tree_model` (seed 11, armature up to 0.1)."""
    return tree_model(11, 0.1)


def frame_id(arm: PinocchioArm) -> int:
    """The arm's frame, as PinocchioArm resolves it."""
    return arm.frame_id


@functools.cache
def fingers_arm() -> PinocchioArm:
    """The Panda with its two prismatic finger joints (the scenarios lock them)."""
    return PinocchioArm(urdf="panda", frame="panda_hand_tcp")


def _cases() -> dict[str, Callable[[], tuple[Any, int]]]:
    cases: dict[str, Callable[[], tuple[Any, int]]] = {}
    for name in SCENARIOS:
        for side in ("leader", "follower"):
            def case(name: str = name, side: str = side) -> tuple[Any, int]:
                arm = scenario_arm(name, side)
                return arm.model, frame_id(arm)
            cases[f"{name}:{side}"] = case
    cases["ur5-mass-scale-payload"] = lambda: (loaded_arm().model, frame_id(loaded_arm()))
    cases["panda-with-fingers"] = lambda: (fingers_arm().model, frame_id(fingers_arm()))
    cases["tree-tool6"] = lambda: (hand_model(), int(hand_model().getFrameId("tool6")))
    cases["tree-tool4"] = lambda: (hand_model(), int(hand_model().getFrameId("tool4")))
    cases["tree-universe"] = lambda: (hand_model(), 0)
    return cases


CASES = _cases()


def states(model: Any, seed: int = 3) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    n = model.nv
    return [(rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 1.5, n), rng.normal(0.0, 3.0, n))
            for _ in range(SAMPLES)]


def assert_close(got: np.ndarray, want: Any, what: str, tol: float = TOL) -> None:
    want = np.asarray(want)
    assert got.shape == want.shape, (what, got.shape, want.shape)
    assert got.dtype == np.float64 and got.flags.c_contiguous, what
    err = float(np.max(np.abs(got - want), initial=0.0))
    scale = max(1.0, float(np.max(np.abs(want), initial=0.0)))
    assert err <= tol * scale, f"{what}: error {err:.3e} for scale {scale:.3e}"


def pinocchio_terms(model: Any, fid: int, q: np.ndarray, dq: np.ndarray,
                    ddq: np.ndarray) -> dict[str, np.ndarray]:
    """Every oracle value, each from its own Pinocchio call on fresh data."""
    d = model.createData()
    pin.forwardKinematics(model, d, q)
    out = {"H": pin.updateFramePlacement(model, d, fid).homogeneous.copy()}
    d = model.createData()
    out["J6"] = pin.computeFrameJacobian(model, d, q, fid, pin.LOCAL_WORLD_ALIGNED).copy()
    out["H_J"] = d.oMf[fid].homogeneous.copy()
    d = model.createData()
    pin.computeJointJacobiansTimeVariation(model, d, q, dq)
    out["dJ6"] = pin.getFrameJacobianTimeVariation(model, d, fid,
                                                   pin.LOCAL_WORLD_ALIGNED).copy()
    d = model.createData()
    out["M"] = pin.crba(model, d, q).copy()
    d = model.createData()
    out["C"] = pin.computeCoriolisMatrix(model, d, q, dq).copy()
    d = model.createData()
    out["g"] = pin.computeGeneralizedGravity(model, d, q).copy()
    d = model.createData()
    out["h"] = pin.nonLinearEffects(model, d, q, dq).copy()
    d = model.createData()
    out["tau"] = pin.rnea(model, d, q, dq, ddq).copy()
    return out


# -- the Chain --------------------------------------------------------------------------
def test_chain_is_a_named_tuple_of_arrays_that_compiles() -> None:
    model, fid = CASES["tree-tool6"]()
    ch = chain_of(model, fid)
    assert isinstance(ch, Chain)
    assert all(isinstance(a, np.ndarray) and a.flags.c_contiguous for a in ch)
    assert ch.parent.tolist() == [-1, 0, 1, 2, 0, 4]
    assert ch.kind.tolist() == [0, 1, 0, 1, 0, 0]
    assert ch.idx_v.tolist() == list(range(6))
    assert ch.subtree_end.tolist() == [6, 4, 4, 4, 6, 6]
    assert ch.support.tolist() == [1, 0, 0, 0, 1, 1]
    assert ch.frame_joint.tolist() == [5]
    assert np.allclose(np.linalg.norm(ch.axis, axis=1), 1.0, rtol=0, atol=1e-15)
    assert np.array_equal(ch.gravity, [0.4, -1.3, -9.6])
    assert np.array_equal(ch.armature, model.armature)
    n, j, s = c_chain_sizes(ch)
    assert (n, j) == (6, 5)
    assert s == pytest.approx(sum(model.inertias[i].mass for i in range(1, 7)) - 9.6)


def test_chain_of_reads_scaled_masses_and_payload() -> None:
    arm, plain = loaded_arm(), scenario_arm("ur5-to-ur10", "leader")
    ch, ch0 = chain_of(arm.model, frame_id(arm)), chain_of(plain.model, frame_id(plain))
    assert np.allclose(ch.mass[:-1], 1.3 * ch0.mass[:-1], rtol=1e-14, atol=0)
    assert ch.mass[-1] == pytest.approx(1.3 * ch0.mass[-1] + 2.0, rel=1e-14)


@pytest.mark.parametrize("make, short", [
    (pin.JointModelFreeFlyer, "JointModelFreeFlyer"),
    (pin.JointModelSpherical, "JointModelSpherical"),
    (pin.JointModelPlanar, "JointModelPlanar"),
    (pin.JointModelRUBX, "JointModelRUBX"),
    (lambda: pin.JointModelComposite(pin.JointModelRX()), "JointModelComposite"),
], ids=["free-flyer", "spherical", "planar", "continuous", "composite"])
def test_chain_of_refuses_other_joints_naming_them(make: Callable[[], Any],
                                                    short: str) -> None:
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "shoulder")
    model.addJoint(j1, make(), pin.SE3.Identity(), "odd_joint")
    with pytest.raises(ValueError, match=rf"'odd_joint' is a {short}"):
        chain_of(model, 0)


def test_chain_of_refuses_a_free_flyer_base() -> None:
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "floating_base")
    with pytest.raises(ValueError, match="'floating_base' is a JointModelFreeFlyer"):
        chain_of(model, 0)


def test_chain_of_refuses_mimic_joints() -> None:
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "finger")
    model.addJoint(j1, pin.JointModelMimic(model.joints[j1], 2.0, 0.0), pin.SE3.Identity(),
                   "finger_mimic")
    with pytest.raises(ValueError, match="'finger_mimic' is a JointModelMimic"):
        chain_of(model, 0)


def test_chain_of_refuses_a_tree_not_in_depth_first_order() -> None:
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "a")
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3.Identity(), "b")
    model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "c")
    model.addJoint(j2, pin.JointModelRX(), pin.SE3.Identity(), "d")
    with pytest.raises(ValueError, match="depth-first"):
        chain_of(model, 0)


def test_chain_of_refuses_a_non_unit_axis_and_angular_gravity() -> None:
    model = pin.Model()
    model.addJoint(0, pin.JointModelRevoluteUnaligned(np.array([1.0, 1.0, 0.0])),
                   pin.SE3.Identity(), "tilted")
    with pytest.raises(ValueError, match="'tilted' has the axis"):
        chain_of(model, 0)
    model = pin.Model()
    model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "a")
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="angular"):
        chain_of(model, 0)


# -- equality with Pinocchio --------------------------------------------------------------
@pytest.mark.parametrize("case", list(CASES))
def test_compiled_functions_equal_pinocchio(case: str) -> None:
    model, fid = CASES[case]()
    ch = chain_of(model, fid)
    for q, dq, ddq in states(model):
        want = pinocchio_terms(model, fid, q, dq, ddq)
        assert_close(c_placement(ch, q), want["H"], "frame_placement")
        H, J6 = c_jacobian(ch, q)
        assert_close(H, want["H_J"], "frame_jacobian H")
        assert_close(J6, want["J6"], "frame_jacobian J6")
        H, J6, dJ6 = c_frame_terms(ch, q, dq)
        assert_close(H, want["H"], "frame_terms H")
        assert_close(J6, want["J6"], "frame_terms J6")
        assert_close(dJ6, want["dJ6"], "frame_terms dJ6")
        assert_close(c_mass(ch, q), want["M"], "mass_matrix")
        assert_close(c_coriolis(ch, q, dq), want["C"], "coriolis_matrix")
        assert_close(c_gravity(ch, q), want["g"], "gravity")
        assert_close(c_nle(ch, q, dq), want["h"], "nonlinear_effects")
        assert_close(c_rnea(ch, q, dq, ddq), want["tau"], "rnea")
        for got, key in zip(c_all(ch, q, dq), ("H", "J6", "dJ6", "M", "C", "g"), strict=True):
            assert_close(got, want[key], f"all_terms {key}")
        M, h = c_fd(ch, q, dq)
        assert_close(M, want["M"], "forward_dynamics_terms M")
        assert_close(h, want["h"], "forward_dynamics_terms h")


@pytest.mark.parametrize("name, side", [("ur5-to-panda", "follower"), ("z1-to-ur5", "leader")])
def test_frame_placement_is_the_arms_own(name: str, side: str) -> None:
    """The frame is the arm's: PinocchioArm's public raw_placement (z1: a body frame)."""
    arm = scenario_arm(name, side)
    ch = chain_of(arm.model, frame_id(arm))
    for q, _, _ in states(arm.model, seed=5)[:5]:
        assert_close(c_placement(ch, q), arm.raw_placement(q), "placement")


def test_coriolis_properties() -> None:
    """``dM/dt - 2 C`` is skew-symmetric, ``dM/dt = C + C^T``, ``C dq + g = nle`` and
    ``C(q, x) y = C(q, y) x`` (Christoffel symbols, symmetric in the last two indices)."""
    for case in ("ur5-to-panda:follower", "so101-to-ur5:leader", "tree-tool6"):
        model, fid = CASES[case]()
        ch = chain_of(model, fid)
        for q, dq, ddq in states(model, seed=8)[:8]:
            assert_close(c_coriolis(ch, q, dq) @ ddq, c_coriolis(ch, q, ddq) @ dq,
                         f"{case} C(q, x) y = C(q, y) x")
            e = FD_STEP
            Mdot = (-c_mass(ch, q + 2 * e * dq) + 8 * c_mass(ch, q + e * dq)
                    - 8 * c_mass(ch, q - e * dq) + c_mass(ch, q - 2 * e * dq)) / (12 * e)
            C = c_coriolis(ch, q, dq)
            N = Mdot - 2 * C
            scale = max(1.0, float(np.abs(Mdot).max()), float(np.abs(C).max()))
            assert np.abs(N + N.T).max() <= FD_TOL * scale, case
            assert np.abs(Mdot - C - C.T).max() <= FD_TOL * scale, case
            assert_close(C @ dq + c_gravity(ch, q), c_nle(ch, q, dq), f"{case} C dq + g")


def test_python_fallback_equals_compiled() -> None:
    """The register_jitable functions run as plain Python too, with the same values."""
    model, fid = CASES["tree-tool6"]()
    ch = chain_of(model, fid)
    q, dq, ddq = states(model, seed=9)[0]
    for got, want in zip(kc.all_terms(ch, q, dq), c_all(ch, q, dq), strict=True):
        assert np.allclose(got, want, rtol=0, atol=1e-13)
    assert np.allclose(kc.rnea(ch, q, dq, ddq), c_rnea(ch, q, dq, ddq), rtol=0, atol=1e-13)


def test_compiled_outputs_are_new_arrays() -> None:
    """Two calls give distinct arrays: nothing is shared between calls or with the chain."""
    model, fid = CASES["ur5-to-ur10:follower"]()
    ch = chain_of(model, fid)
    q, dq, _ = states(model)[0]
    first, second = c_all(ch, q, dq), c_all(ch, q, dq)
    for a, b in zip(first, second, strict=True):
        assert not np.shares_memory(a, b)
        assert np.array_equal(a, b)
    first[3][:] = 0.0
    assert np.array_equal(c_all(ch, q, dq)[3], second[3])
