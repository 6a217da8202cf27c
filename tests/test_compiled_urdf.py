"""URDF arms compiled end to end (issue 24): one loop type for every arm pair, n != m too.

The compiled loop's terms come from :mod:`armsync.models.chain` (Pinocchio's algorithms
on the model's own data, tests/test_chain.py); here: the backend choice, the screened
singularity measure, one compile for every pair of URDF arms, and the continuous engine
for a redundant follower. (Compiled = numpy on every built-in: tests/test_one_law.py.)
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest

import armsync
from armsync.errors import InputError
from armsync.fast.backend import resolve_backend
from armsync.models.pose import (
    coordinate_singularity,
    screened_singularity,
    sigma_min_floor,
)
from tests.conftest import with_sim


@numba.njit(cache=False)
def _floor(A):  # noqa: ANN001, ANN202
    return sigma_min_floor(A)


@numba.njit(cache=False)
def _screened(H, J6, R_ref, rows, thr):  # noqa: ANN001, ANN202
    return screened_singularity(H, J6, R_ref, rows, thr)


@pytest.mark.parametrize("shape", [(6, 6), (6, 7), (3, 6), (4, 5), (7, 6), (2, 2)])
def test_the_floor_bounds_sigma_min_within_sqrt_k(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(3)
    k = min(shape)
    for _ in range(100):
        A = rng.normal(size=shape) * rng.uniform(1e-3, 3.0, size=shape[1])
        s = np.linalg.svd(A, compute_uv=False)[-1]
        b = _floor(A)
        assert s / np.sqrt(k) * (1 - 1e-12) <= b <= s * (1 + 1e-12)
    assert _floor(np.zeros(shape)) == 0.0  # not positive definite: the SVD decides


@pytest.mark.parametrize("name", ["ur5-to-ur10", "so101-to-ur5"])
def test_the_screened_measure_is_on_the_exact_side_of_the_threshold(name: str) -> None:
    """Near singular and far from it: ``screened < thr`` exactly when ``exact < thr``."""
    arm = armsync.load_scenario(name).follower
    rng = np.random.default_rng(7)
    sides = set()
    for k in range(300):
        q = rng.uniform(-np.pi, np.pi, arm.n)
        if k % 3 == 0:
            q[2] = rng.normal(0.0, 0.02)  # the UR elbow stretched: near singular
        H, J6 = (np.asarray(a) for a in arm.raw_placement_jacobian(q))
        exact = coordinate_singularity(H, J6, arm.reference_rotation, arm.coordinate_rows)
        for thr in (1e-3, 0.05, 0.3):
            got = _screened(H, J6, arm.reference_rotation, arm.coordinate_rows, thr)
            assert (got < thr) == (exact < thr), (q, thr, got, exact)
            assert got <= exact * (1 + 1e-12)
            if got < thr:
                assert got == pytest.approx(exact, rel=1e-12)  # exact below
            sides.add(exact < thr)
    assert sides == {True, False}


def test_auto_compiles_urdf_pairs_and_says_why_not() -> None:
    for name in ("ur5-to-ur10", "ur5-to-panda", "so101-to-ur5", "z1-to-ur5"):
        assert resolve_backend(armsync.load_scenario(name), "auto") == "numba", name
    sc = with_sim(armsync.load_scenario("ur5-to-ur10"), mode="sampled")
    adaptive = dataclasses.replace(sc, follower_control=dataclasses.replace(
        sc.follower_control, law="adaptive"))
    assert resolve_backend(adaptive, "auto") == "numpy"
    with pytest.raises(InputError, match="'numba' cannot compile this scenario: the adaptive"):
        resolve_backend(adaptive, "numba")


@pytest.mark.slow
def test_one_compile_serves_every_pair_of_urdf_arms_of_one_size() -> None:
    """Arms are data (:class:`UrdfArrays`), records size-free: every pair shares one type.

    The gain records' fields are sized by the arms (``K_p`` is m x m, the null-space
    posture n), but their compiled type is not (:mod:`armsync.records`): a 6 -> 7 pair
    and a 5 -> 6 pair run on the compile of the 6 -> 6 pair.
    """
    from armsync.fast import urdf

    def run(name: str) -> int:
        res = armsync.simulate(with_sim(armsync.load_scenario(name), mode="sampled",
                                        t_end=0.02))
        assert res.status == "ok"
        return len(urdf.sampled_loop.signatures)

    first = run("ur5-to-ur10")
    assert run("z1-to-ur5") == first  # another 6 -> 6 pair: no compile
    assert run("ur5-to-panda") == first  # 6 -> 7: records of other sizes, the same type
    assert run("so101-to-ur5") == first  # 5 -> 6, a mapped workspace


@pytest.mark.slow
def test_the_continuous_engine_takes_a_redundant_follower() -> None:
    """ur5-to-panda (6 -> 7) as one ODE: compiled equals numpy; the follower tracks."""
    sc = with_sim(armsync.load_scenario("ur5-to-panda"), mode="continuous", t_end=0.3)
    a, b = (armsync.simulate(with_sim(sc, backend=k)) for k in ("numpy", "numba"))
    assert a.status == b.status == "ok"
    assert a["q"].shape[1] == 7 and a["q_m"].shape[1] == 6
    for key in ("tau", "x", "x_v", "q"):
        scale = max(1.0, float(np.max(np.abs(a[key]))))
        assert np.max(np.abs(a[key] - b[key])) <= 1e-7 * scale, key
    sampled = armsync.simulate(with_sim(sc, mode="sampled"))
    assert np.max(np.abs(sampled["x"] - b["x"])) < 1e-3  # the same loop, sampled at 1 kHz


def test_the_arrays_regressor_is_the_arms() -> None:
    """:func:`urdf_terms.regressor` (ready for a compiled adaptive law) = PinocchioArm's."""
    from armsync.fast.family import compiled_arm
    from armsync.models import urdf_terms

    sc = armsync.load_scenario("ur5-to-ur10")
    arm = dataclasses.replace(sc.follower, armature=0.3, joint_friction=1.5)
    c = compiled_arm(arm, sc)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, dq, v, a = (rng.uniform(-1.0, 1.0, 6) for _ in range(4))
        Y, known = urdf_terms.regressor(c, q, dq, v, a)
        Y0, known0 = arm.regressor(q, dq, v, a)
        assert np.allclose(Y, Y0, rtol=0, atol=1e-12 * np.abs(Y0).max())
        assert np.allclose(known, known0, rtol=0, atol=1e-12 * np.abs(known0).max())
