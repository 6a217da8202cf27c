"""armsync.models.chain_aba: the compiled articulated-body algorithm equals ``pin.aba``.

:func:`~armsync.models.chain_aba.aba` runs through a small ``numba.njit`` wrapper (the
compiled code) on the arms of the built-in URDF scenarios, an arm with scaled masses and
a payload, a scenario arm given a rotor inertia (``model.armature``) and a hand-built
tree with unaligned revolute and prismatic joints, armature and an oblique gravity.
Pinocchio is the oracle (``pin.aba``, both conventions); the compiled
``M^{-1} (tau - h)`` of :func:`armsync.models.chain.forward_dynamics_terms` is a second.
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
from armsync.models.chain import chain_of
from armsync.models.chain_aba import aba
from tests.chain_models import loaded_arm, scenario_arm, tree_model

#: Agreement with ``pin.aba``, relative to the largest entry (absolute for O(1) values).
TOL = 1e-12
#: Agreement with ``solve(M, tau - h)`` (an LU solve: its rounding grows with cond(M)).
SOLVE_TOL = 1e-10
#: Samples per model.
SAMPLES = 20


@numba.njit
def c_aba(ch, q, dq, tau):  # noqa: ANN001, ANN201
    return aba(ch, q, dq, tau)


@numba.njit
def c_solve(ch, q, dq, tau):  # noqa: ANN001, ANN201
    M, h = kc.forward_dynamics_terms(ch, q, dq)
    return np.linalg.solve(M, tau - h)


@numba.njit
def c_rnea(ch, q, dq, ddq):  # noqa: ANN001, ANN201
    return kc.rnea(ch, q, dq, ddq)


# -- models -----------------------------------------------------------------------------
@functools.cache
def scenario_case(name: str, side: str) -> tuple[Any, int]:
    arm = scenario_arm(name, side)
    return arm.model, arm.frame_id


@functools.cache
def loaded_case() -> tuple[Any, int]:
    return loaded_arm().model, loaded_arm().frame_id


@functools.cache
def ur10_armature_case() -> tuple[Any, int]:
    """The UR10 follower (a copy) with gear-motor rotor inertias of 0.1 .. 2 kg m^2."""
    model, fid = scenario_case("ur5-to-ur10", "follower")
    model = pin.Model(model)
    model.armature = np.linspace(2.0, 0.1, model.nv)
    return model, fid


def tree_case() -> tuple[Any, int]:
    """:func:`tests.chain_models.tree_model` (seed 17, armature up to 0.5), at ``tool6``."""
    model = tree_model(17, 0.5)
    return model, int(model.getFrameId("tool6"))


CASES: dict[str, Callable[[], tuple[Any, int]]] = {
    "ur5-to-ur10:leader": lambda: scenario_case("ur5-to-ur10", "leader"),
    "ur5-to-ur10:follower": lambda: scenario_case("ur5-to-ur10", "follower"),
    "ur5-to-panda:follower": lambda: scenario_case("ur5-to-panda", "follower"),
    "so101-to-ur5:leader": lambda: scenario_case("so101-to-ur5", "leader"),
    "z1-to-ur5:leader": lambda: scenario_case("z1-to-ur5", "leader"),
    "ur5-mass-scale-payload": loaded_case,
    "ur10-armature": ur10_armature_case,
    "tree-armature-prismatic": tree_case,
}


def states(model: Any, seed: int = 4) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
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


# -- the models are what the tests claim ----------------------------------------------------
def test_the_armature_cases_have_armature_a_prismatic_joint_and_oblique_gravity() -> None:
    model, fid = tree_case()
    ch = chain_of(model, fid)
    assert ch.kind.tolist() == [0, 1, 0, 1, 0, 0]
    assert ch.parent.tolist() == [-1, 0, 1, 2, 0, 4]
    assert np.all(ch.armature >= 0.01)
    assert np.array_equal(ch.gravity, [0.4, -1.3, -9.6])
    model, fid = ur10_armature_case()
    assert np.array_equal(chain_of(model, fid).armature, np.linspace(2.0, 0.1, 6))
    assert not np.any(scenario_case("ur5-to-ur10", "follower")[0].armature)  # a copy


# -- equality with Pinocchio ------------------------------------------------------------
@pytest.mark.parametrize("case", list(CASES))
def test_compiled_aba_equals_pinocchio_and_the_mass_matrix_solve(case: str) -> None:
    model, fid = CASES[case]()
    ch = chain_of(model, fid)
    for q, dq, tau in states(model):
        got = c_aba(ch, q, dq, tau)
        assert_close(got, pin.aba(model, model.createData(), q, dq, tau), f"{case} aba")
        assert_close(got, pin.aba(model, model.createData(), q, dq, tau,
                                  pin.Convention.WORLD), f"{case} aba (world convention)")
        assert_close(got, c_solve(ch, q, dq, tau), f"{case} solve(M, tau - h)", SOLVE_TOL)


@pytest.mark.parametrize("case", ["ur10-armature", "tree-armature-prismatic"])
def test_armature_adds_to_the_joint_inertia(case: str) -> None:
    """With ``model.armature`` zeroed the accelerations move far beyond the tolerance, and
    ``aba`` follows ``pin.aba`` there too: the armature is in ``D_i``, not ignored."""
    model, fid = CASES[case]()
    bare = pin.Model(model)
    bare.armature = np.zeros(model.nv)
    ch, ch0 = chain_of(model, fid), chain_of(bare, fid)
    for q, dq, tau in states(model, seed=6)[:5]:
        with_arm, without = c_aba(ch, q, dq, tau), c_aba(ch0, q, dq, tau)
        assert_close(without, pin.aba(bare, bare.createData(), q, dq, tau), f"{case} bare")
        scale = max(1.0, float(np.abs(without).max()))
        assert float(np.abs(with_arm - without).max()) > 1e-3 * scale, case
        # M ddq = tau - h with the armature on M's diagonal (rnea adds armature * ddq)
        assert_close(c_rnea(ch, q, dq, with_arm), tau, f"{case} rnea(aba) = tau", 1e-11)


def test_gravity_alone_and_a_free_fall() -> None:
    """At rest with ``tau = g(q)`` the arm holds still; with ``tau = 0`` and no gravity it
    stays at rest; with ``tau = 0`` it falls as ``pin.aba`` says."""
    model, fid = CASES["ur5-to-panda:follower"]()
    ch = chain_of(model, fid)
    q, _, _ = states(model, seed=7)[0]
    rest = np.zeros(model.nv)
    g = pin.computeGeneralizedGravity(model, model.createData(), q)
    assert_close(c_aba(ch, q, rest, g.copy()), rest, "holding torque")
    fall = c_aba(ch, q, rest, rest)
    assert float(np.abs(fall).max()) > 1.0
    assert_close(fall, pin.aba(model, model.createData(), q, rest, rest), "free fall")
    weightless = pin.Model(model)
    weightless.gravity.linear = np.zeros(3)
    assert_close(c_aba(chain_of(weightless, fid), q, rest, rest), rest, "weightless")


def test_python_fallback_equals_compiled() -> None:
    """The register_jitable function runs as plain Python too, with the same values."""
    model, fid = tree_case()
    ch = chain_of(model, fid)
    for q, dq, tau in states(model, seed=9)[:3]:
        assert np.allclose(aba(ch, q, dq, tau), c_aba(ch, q, dq, tau), rtol=0, atol=1e-12)


def test_aba_is_pure() -> None:
    """Inputs are left as they are; two calls give distinct, equal arrays."""
    model, fid = CASES["ur5-to-ur10:follower"]()
    ch = chain_of(model, fid)
    q, dq, tau = states(model)[0]
    copies = [a.copy() for a in (q, dq, tau, *ch)]
    first, second = c_aba(ch, q, dq, tau), c_aba(ch, q, dq, tau)
    assert not np.shares_memory(first, second)
    assert np.array_equal(first, second)
    for a, b in zip((q, dq, tau, *ch), copies, strict=True):
        assert np.array_equal(a, b)
