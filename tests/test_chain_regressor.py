"""armsync.models.chain_regressor: the compiled regressors equal Pinocchio's, to 1e-12.

Each function runs through a small ``numba.njit`` wrapper (the compiled code) on the arms
of the built-in URDF scenarios, a UR5 with scaled masses and a payload, and a hand-built
tree with unaligned revolute and prismatic joints, armature and an oblique gravity. The
oracles: :func:`armsync.models.pinocchio_dynamics.slotine_li_regressor` (Pinocchio's
``computeJointTorqueRegressor`` polarized), ``computeJointTorqueRegressor`` itself, and
``Y theta = M a + C(q, dq) v + g`` from ``crba``, ``computeCoriolisMatrix`` and
``computeGeneralizedGravity``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import pinocchio as pin
import pytest

from armsync.models import chain_regressor as cr
from armsync.models.chain_data import chain_of
from armsync.models.pinocchio_dynamics import dynamic_parameters, slotine_li_regressor
from tests.chain_models import loaded_arm, scenario_arm, tree_model

#: Agreement of the regressors with Pinocchio's, relative to the Frobenius norm.
TOL = 1e-12
#: Agreement of ``Y theta`` with ``M a + C v + g``, relative to its norm.
TORQUE_TOL = 1e-10
#: Samples per arm.
SAMPLES = 20


# -- compiled wrappers ------------------------------------------------------------------
@numba.njit
def c_slotine_li(ch, q, dq, v, a):  # noqa: ANN001, ANN201
    return cr.slotine_li_regressor(ch, q, dq, v, a)


@numba.njit
def c_joint_torque(ch, q, dq, ddq):  # noqa: ANN001, ANN201
    return cr.joint_torque_regressor(ch, q, dq, ddq)


# -- models -----------------------------------------------------------------------------
def tree() -> Any:
    """:func:`tests.chain_models.tree_model` (seed 17, armature up to 0.1)."""
    return tree_model(17, 0.1)


def _cases() -> dict[str, Callable[[], tuple[Any, int]]]:
    cases: dict[str, Callable[[], tuple[Any, int]]] = {}
    for name, side in (("ur5-to-ur10", "leader"), ("ur5-to-ur10", "follower"),
                       ("ur5-to-panda", "follower"), ("so101-to-ur5", "leader"),
                       ("z1-to-ur5", "leader")):
        def case(name: str = name, side: str = side) -> tuple[Any, int]:
            arm = scenario_arm(name, side)
            return arm.model, arm.frame_id
        cases[f"{name}:{side}"] = case
    cases["ur5-mass-scale-payload"] = lambda: (loaded_arm().model, loaded_arm().frame_id)
    cases["tree"] = lambda: (tree(), 0)
    return cases


CASES = _cases()


def states(n: int, seed: int = 4) -> list[tuple[np.ndarray, ...]]:
    """``SAMPLES`` random ``(q, dq, v, a)``, fixed seed."""
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 1.5, n), rng.normal(0.0, 1.5, n),
             rng.normal(0.0, 3.0, n)) for _ in range(SAMPLES)]


def assert_close(got: np.ndarray, want: Any, what: str, tol: float = TOL) -> None:
    """``|got - want| <= tol |want|`` (Frobenius norms), same shape, float64, C order."""
    want = np.asarray(want)
    assert got.shape == want.shape, (what, got.shape, want.shape)
    assert got.dtype == np.float64 and got.flags.c_contiguous, what
    err = float(np.linalg.norm(got - want))
    scale = float(np.linalg.norm(want))
    assert scale > 0.0, what
    assert err <= tol * scale, f"{what}: error {err:.3e} for norm {scale:.3e}"


# -- equality with Pinocchio --------------------------------------------------------------
@pytest.mark.parametrize("case", list(CASES))
def test_slotine_li_regressor_equals_pinocchios(case: str) -> None:
    model, fid = CASES[case]()
    ch = chain_of(model, fid)
    theta = dynamic_parameters(model)
    for k, (q, dq, v, a) in enumerate(states(model.nv)):
        Y = c_slotine_li(ch, q, dq, v, a)
        assert_close(Y, slotine_li_regressor(model, model.createData(), q, dq, v, a),
                     f"{case} #{k} Y")
        d = model.createData()
        M = pin.crba(model, d, q).copy() - np.diag(model.armature)  # theta has no armature
        d = model.createData()
        C = pin.computeCoriolisMatrix(model, d, q, dq).copy()
        d = model.createData()
        g = pin.computeGeneralizedGravity(model, d, q).copy()
        assert_close(Y @ theta, M @ a + C @ v + g, f"{case} #{k} Y theta", TORQUE_TOL)


@pytest.mark.parametrize("case", list(CASES))
def test_joint_torque_regressor_equals_pinocchios(case: str) -> None:
    model, fid = CASES[case]()
    ch = chain_of(model, fid)
    theta = dynamic_parameters(model)
    for k, (q, dq, _, ddq) in enumerate(states(model.nv, seed=6)):
        R = c_joint_torque(ch, q, dq, ddq)
        want = pin.computeJointTorqueRegressor(model, model.createData(), q, dq, ddq)
        assert_close(R, want, f"{case} #{k} R")
        tau = pin.rnea(model, model.createData(), q, dq, ddq) - model.armature * ddq
        assert_close(R @ theta, tau, f"{case} #{k} R theta", TORQUE_TOL)


def test_the_regressor_is_bilinear_in_the_velocities_with_gravity_once() -> None:
    """``Y(q, dq, v, a) = Y(q, v, dq, a)`` (Christoffel symbols), ``Y(q, w, w, a) = R(q, w,
    a)``, and gravity appears once: ``Y(q, 0, 0, 0) theta = g``, ``Y(q, dq, v, 0) -
    Y(q, 0, 0, 0)`` is linear in ``v``."""
    model, fid = CASES["ur5-to-panda:follower"]()
    ch = chain_of(model, fid)
    theta = dynamic_parameters(model)
    zero = np.zeros(model.nv)
    for q, dq, v, a in states(model.nv, seed=9)[:5]:
        Y = c_slotine_li(ch, q, dq, v, a)
        assert_close(c_slotine_li(ch, q, v, dq, a), Y, "symmetric in (dq, v)")
        assert_close(c_slotine_li(ch, q, dq, dq, a), c_joint_torque(ch, q, dq, a), "Y = R")
        Y0 = c_slotine_li(ch, q, zero, zero, zero)
        assert_close(Y0 @ theta, pin.computeGeneralizedGravity(model, model.createData(), q),
                     "gravity", TORQUE_TOL)
        assert_close(c_slotine_li(ch, q, dq, 2.0 * v, zero) - Y0,
                     2.0 * (c_slotine_li(ch, q, dq, v, zero) - Y0), "linear in v")


def test_python_fallback_equals_compiled() -> None:
    """The register_jitable functions run as plain Python too, with the same values."""
    model, fid = CASES["tree"]()
    ch = chain_of(model, fid)
    q, dq, v, a = states(model.nv, seed=2)[0]
    assert np.allclose(cr.slotine_li_regressor(ch, q, dq, v, a), c_slotine_li(ch, q, dq, v, a),
                       rtol=0, atol=1e-13)


def test_outputs_are_new_arrays_and_inputs_are_unchanged() -> None:
    model, fid = CASES["ur5-to-ur10:follower"]()
    ch = chain_of(model, fid)
    q, dq, v, a = states(model.nv)[0]
    copies = [x.copy() for x in (q, dq, v, a)]
    first, second = c_slotine_li(ch, q, dq, v, a), c_slotine_li(ch, q, dq, v, a)
    assert not np.shares_memory(first, second)
    assert np.array_equal(first, second)
    assert first.shape == (6, 60)
    for x, x0 in zip((q, dq, v, a), copies, strict=True):
        assert np.array_equal(x, x0)
