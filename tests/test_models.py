"""Properties of the two-link model on seeded random states."""

from __future__ import annotations

import numpy as np
import pytest

from armsync.models import ArmModel, Planar2

#: Central finite-difference step; truncation error ~h^2 * (third derivative ~1e3) ~ 1e-9.
FD_STEP = 1e-6
#: Tolerance for finite-difference comparisons, relative to the matrix scale (h^2 term
#: and round-off eps/h ~ 1e-10 both well below it).
FD_RTOL = 1e-7
#: Random states per property.
N_STATES = 25

ARMS = {"leader": Planar2(), "follower": Planar2(a1=1.2, a2=1.2),
        "torque": Planar2(drive="torque"), "odd": Planar2(a1=0.7, a2=1.3, l1=0.2, m_l2=12.0,
                                                          k_r2=50.0, I_m2=0.01)}


def states(seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)) for _ in range(N_STATES)]


def dM_dt(model: ArmModel, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    return (model.mass_matrix(q + FD_STEP * dq) - model.mass_matrix(q - FD_STEP * dq)) / (
        2 * FD_STEP)


def christoffel_C(model: ArmModel, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) dq_k, by finite differences."""
    n = q.size
    dM = np.empty((n, n, n))  # dM[k] = dM/dq_k
    for k in range(n):
        e = np.zeros(n)
        e[k] = FD_STEP
        dM[k] = (model.mass_matrix(q + e) - model.mass_matrix(q - e)) / (2 * FD_STEP)
    C = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            C[i, j] = sum(0.5 * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * dq[k]
                          for k in range(n))
    return C


@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_symmetric_positive_definite(name: str) -> None:
    model = ARMS[name]
    for q, _ in states(1):
        M = model.mass_matrix(q)
        assert np.array_equal(M, M.T)
        assert np.min(np.linalg.eigvalsh(M)) > 0.0


@pytest.mark.parametrize("name", ARMS)
def test_dM_minus_2C_is_skew_symmetric(name: str) -> None:
    model = ARMS[name]
    for q, dq in states(2):
        N = dM_dt(model, q, dq) - 2.0 * model.coriolis_matrix(q, dq)
        scale = np.max(np.abs(model.mass_matrix(q))) * np.max(np.abs(dq))
        assert np.max(np.abs(N + N.T)) < FD_RTOL * scale
        # and it is not trivially zero: the skew part carries the Coriolis terms
        assert np.max(np.abs(N)) > 1e-3 * scale


@pytest.mark.parametrize("name", ARMS)
def test_coriolis_equals_christoffel_symbols(name: str) -> None:
    model = ARMS[name]
    for q, dq in states(3):
        C = model.coriolis_matrix(q, dq)
        scale = np.max(np.abs(model.mass_matrix(q))) * np.max(np.abs(dq))
        assert np.max(np.abs(C - christoffel_C(model, q, dq))) < FD_RTOL * scale


@pytest.mark.parametrize("name", ARMS)
def test_jacobian_and_its_derivative_match_finite_differences(name: str) -> None:
    model = ARMS[name]
    for q, dq in states(4):
        J = model.jacobian(q)
        J_fd = np.column_stack([
            (model.fk(q + FD_STEP * e) - model.fk(q - FD_STEP * e)) / (2 * FD_STEP)
            for e in np.eye(2)])
        assert np.max(np.abs(J - J_fd)) < FD_RTOL * 3.0
        dJ_fd = (model.jacobian(q + FD_STEP * dq) - model.jacobian(q - FD_STEP * dq)) / (
            2 * FD_STEP)
        assert np.max(np.abs(model.jacobian_dot(q, dq) - dJ_fd)) < FD_RTOL * 3.0 * 3.0


def test_gravity_is_gradient_of_potential_energy() -> None:
    """g(q) = dU/dq with U from the link and motor masses at their heights (-y gravity)."""
    p = Planar2()
    g0 = 9.81

    def potential(q: np.ndarray) -> float:
        y1 = p.l1 * np.sin(q[0])
        y_m2 = p.a1 * np.sin(q[0])
        y2 = p.a1 * np.sin(q[0]) + p.l2 * np.sin(q[0] + q[1])
        return g0 * (p.m_l1 * y1 + p.m_m2 * y_m2 + p.m_l2 * y2)

    for q, _ in states(5):
        grad = np.array([(potential(q + FD_STEP * e) - potential(q - FD_STEP * e)) / (2 * FD_STEP)
                         for e in np.eye(2)])
        assert np.allclose(p.gravity(q), grad, rtol=0, atol=1e-6)


def test_paper_parameters_give_the_book_inertia_terms() -> None:
    """Spot values of M at q2 = pi/2 from the parameters of Sect. 6 (hand-computed)."""
    M = Planar2().mass_matrix(np.array([0.3, np.pi / 2]))
    # b11 = I1 + m1 l1^2 + kr^2 Im + I2 + m2 (a1^2 + l2^2) + Im + mm2 a1^2
    assert M[0, 0] == pytest.approx(10 + 12.5 + 10 + 10 + 50 * 1.25 + 0.001 + 5)
    assert M[0, 1] == pytest.approx(10 + 12.5 + 0.1)  # k_r2 I_m2 = 0.1 coupling
    assert M[1, 1] == pytest.approx(10 + 12.5 + 10)


def test_drive_models_set_the_joint_friction() -> None:
    assert np.allclose(Planar2().friction_matrix(np.zeros(2)), 100**2 * (0.001 + 2 * 2 / 10)
                       * np.eye(2))
    assert np.allclose(Planar2(drive="torque").friction_matrix(np.zeros(2)), 10.0 * np.eye(2))


def test_inverse_kinematics_round_trip_on_elbow_branch() -> None:
    rng = np.random.default_rng(6)
    for arm in ARMS.values():
        for _ in range(N_STATES):
            r = rng.uniform(abs(arm.a1 - arm.a2) + 0.05, arm.a1 + arm.a2 - 0.05)
            phi = rng.uniform(-np.pi, np.pi)
            x = r * np.array([np.cos(phi), np.sin(phi)])
            q = arm.inverse_kinematics(x)
            assert 0.0 < q[1] < np.pi
            assert np.allclose(arm.fk(q), x, atol=1e-12)


def test_inverse_kinematics_rejects_unreachable_points() -> None:
    with pytest.raises(ValueError, match="outside the open workspace"):
        Planar2().inverse_kinematics(np.array([2.5, 0.0]))


def test_keyword_overrides_and_invalid_parameters() -> None:
    assert Planar2(a1=1.2, a2=1.2).fk(np.zeros(2))[0] == pytest.approx(2.4)
    with pytest.raises(ValueError, match="Planar2.m_l1"):
        Planar2(m_l1=-1.0)
    with pytest.raises(ValueError, match="Planar2.a2"):
        Planar2(a2=float("nan"))
    with pytest.raises(ValueError, match="Planar2.drive"):
        Planar2(drive="current")  # type: ignore[arg-type]
    assert isinstance(Planar2(), ArmModel)
