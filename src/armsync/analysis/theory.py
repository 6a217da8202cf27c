r"""Gain design from Theorems 1-2 of [1]_ and the balls that given gains guarantee.

Two variants of every formula, both named:

``"paper"``
    The formulas as printed: (16)-(17) for ``L1``, ``L2`` and (31) (leading minus
    restored) for ``K_p``, ``K_d``. The step to (15) uses ``||J_m|| <= 1``, and (31)
    carries no leader speed at all.
``"corrected"``
    What the proofs need. Assumption 3 bounds the *joint* speed, ``||dq_m|| <= V_M``,
    but (12) is driven by ``dx_m = J_m(q_m) dq_m``, so every ``V_M`` of (15)-(17)
    becomes ``J_M V_M`` with ``J_M = max ||J_m(q)||`` over the leader's joint space
    (:func:`jacobian_bound`; ``sqrt(5)`` for two 1 m links). In (30) the disturbance
    ``-s^T M L1 dx_m`` is bounded by ``M_M L1_M J_M V_M ||s||``, and for
    ``||(e, s)|| >= delta_e`` one has ``||s|| <= ||(e, s)||^2 / delta_e``, so (31) holds
    with ``c = M_M L1_M J_M V_M / delta_e`` in place of the printed
    ``M_M L1_M / (2 delta_e)``. Finally (17) does not follow from (15): with
    ``lambda = 2 / ell`` and ``L1_M = ell L1_m`` the ``||z||^2`` bracket of (15) needs
    ``L2_m >= 2 + 3 ell^2/4 + (1 + ell^2/4) 3v/delta_v``, twice the printed last term;
    the corrected variant uses that (the paper's (17) gives a ball about twice
    ``delta_v``, which :func:`virtual_ball_radius` shows).

The operational-space inertia of an arm is unbounded near its singularities, so P1's
``M_M`` exists only on a region away from them; :func:`opspace_bounds_on_path`
computes ``M_M`` and ``F_m`` of the follower over the configurations that reach the
desired path.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from armsync.models.base import ArmModel, Array
from armsync.models.opspace import opspace_terms
from armsync.models.path import TrapezoidalPath

Variant = Literal["paper", "corrected"]
VARIANTS: tuple[Variant, ...] = ("paper", "corrected")

#: Joint-space grid points per joint for the Jacobian bound (includes q = 0 and +-pi).
JACOBIAN_GRID = 121
#: Largest number of Jacobian evaluations for the bound (grid or samples).
JACOBIAN_MAX_POINTS = 20_000
#: Path points at which the follower's M_x and F_x are bounded.
PATH_POINTS = 201
#: Values of lambda searched when inverting (15) for the ball of given gains.
LAMBDA_GRID = np.logspace(-4.0, 4.0, 4001)


class GainDesignError(ValueError):
    """A gain design request that the theorems cannot satisfy; the message says why."""


def _min_max_eig(A: Array) -> tuple[float, float]:
    w = np.linalg.eigvalsh(0.5 * (A + A.T))
    return float(w[0]), float(w[-1])


def require_definite_Vv(L2: Array) -> None:
    """Raise :class:`GainDesignError` if ``V_v`` of (13) is not positive definite."""
    l2m = _min_max_eig(np.asarray(L2, dtype=float))[0]
    if l2m <= 0.25:
        raise GainDesignError(f"L2: smallest eigenvalue {l2m:g} <= 1/4 makes V_v of (13) "
                              "indefinite; Theorem 1 does not apply")


def jacobian_bound(model: ArmModel, grid: int = JACOBIAN_GRID) -> float:
    """``J_M = max_q ||J(q)||_2`` over ``[-pi, pi]^n`` (computed, not assumed).

    A full grid for small ``n``; beyond :data:`JACOBIAN_MAX_POINTS` grid points, that many
    seeded uniform samples (an estimate from below), skipping samples where the
    Jacobian does not exist (orientation-representation singularities).
    """
    if grid**model.n <= JACOBIAN_MAX_POINTS:
        axes = [np.linspace(-math.pi, math.pi, grid)] * model.n
        qs = np.array(np.meshgrid(*axes)).reshape(model.n, -1).T
    else:
        qs = np.random.default_rng(0).uniform(-math.pi, math.pi, (JACOBIAN_MAX_POINTS, model.n))
    best = 0.0
    for q in qs:
        try:
            best = max(best, float(np.linalg.norm(model.jacobian(q), 2)))
        except np.linalg.LinAlgError:
            continue
    return best


@dataclass(frozen=True)
class OpSpaceBounds:
    """Bounds of P1 and Assumption 1 over the configurations reaching the path."""

    M_M: float
    M_m: float
    F_m: float
    min_singularity_measure: float


def opspace_bounds_on_path(model: ArmModel, path: TrapezoidalPath,
                           points: int = PATH_POINTS) -> OpSpaceBounds:
    """``M_M``, ``M_m`` of ``M_x`` and ``F_m`` of ``F_x`` along the path (IK branch of the arm)."""
    x0, x1 = np.asarray(path.x_start), np.asarray(path.x_end)
    M_M, M_m, F_m, sing = 0.0, math.inf, math.inf, math.inf
    for lam in np.linspace(0.0, 1.0, points):
        q = model.inverse_kinematics((1.0 - lam) * x0 + lam * x1)
        op = opspace_terms(model, q, np.zeros(model.n))
        lo, hi = _min_max_eig(op.M_x)
        M_M, M_m = max(M_M, hi), min(M_m, lo)
        F_m = min(F_m, _min_max_eig(op.F_x)[0])
        sing = min(sing, model.singularity_measure(q))
    return OpSpaceBounds(M_M, M_m, F_m, sing)


def _speed(variant: Variant, V_M: float, J_M: float | None) -> float:
    if not (math.isfinite(V_M) and V_M >= 0.0):
        raise GainDesignError(f"V_M: must be a finite number >= 0, got {V_M!r}")
    if variant == "paper":
        return V_M
    if variant != "corrected":
        raise GainDesignError(f"variant: expected 'paper' or 'corrected', got {variant!r}")
    if J_M is None or not (math.isfinite(J_M) and J_M > 0.0):
        raise GainDesignError("J_M: the corrected variant needs the leader's Jacobian bound")
    return J_M * V_M


@dataclass(frozen=True)
class VirtualDesign:
    """``L1``, ``L2`` smallest eigenvalues from (16)-(17) for the ball radius ``delta_v``."""

    variant: Variant
    V_M: float
    J_M: float
    delta_v: float
    ell: float
    L1_m: float
    L2_m: float


def design_virtual_gains(V_M: float, delta_v: float, ell: float = 1.0, *,
                         variant: Variant = "corrected",
                         J_M: float | None = None) -> VirtualDesign:
    """Smallest eigenvalues of ``L1``, ``L2`` by (16)-(17) of [1]_.

    ``ell >= 1`` is the allowed spread ``L_{i,M} <= ell L_{i,m}``; ``L_i = L_{i,m} I``
    meets it for any ``ell``.
    """
    if not (math.isfinite(delta_v) and delta_v > 0.0):
        raise GainDesignError(f"delta_v: must be a finite number > 0, got {delta_v!r}")
    if not (math.isfinite(ell) and ell >= 1.0):
        raise GainDesignError(f"ell: must be >= 1 (largest over smallest eigenvalue), "
                              f"got {ell!r}")
    v = _speed(variant, V_M, J_M)
    L1_m = 3.0 + 3.0 * v / delta_v  # (16)
    # (17); the corrected variant doubles the last term, which is what (15) needs
    last = 1.5 * v / delta_v if variant == "paper" else 3.0 * v / delta_v
    L2_m = 2.0 + 0.75 * ell**2 + (1.0 + 0.25 * ell**2) * last  # (17)
    require_definite_Vv(np.array([[L2_m]]))
    return VirtualDesign(variant, V_M, 1.0 if variant == "paper" else float(J_M or 1.0),
                         delta_v, ell, L1_m, L2_m)


@dataclass(frozen=True)
class FollowerDesign:
    """``K_p``, ``K_d`` smallest eigenvalues from (31) for the ball radius ``delta_e``."""

    variant: Variant
    delta_e: float
    c: float
    K_p_m: float
    K_d_m: float


def _follower_c(variant: Variant, M_M: float, L1_M: float, V_M: float, J_M: float | None
                ) -> float:
    """Coefficient ``c * delta_e`` of the disturbance term in (31)."""
    if variant == "paper":
        return 0.5 * M_M * L1_M  # (31) as printed
    return M_M * L1_M * _speed("corrected", V_M, J_M)


def design_follower_gains(delta_e: float, *, Lambda_m: float, L1_M: float, M_M: float,
                          F_m: float, variant: Variant = "corrected", V_M: float = 0.0,
                          J_M: float | None = None) -> FollowerDesign:
    """Smallest eigenvalues of ``K_p``, ``K_d`` making (31) give ``dV_e <= -||(e, s)||^2``.

    (31): ``dV_e <= -(F_m + K_dm - c)||s||^2 - (Lambda_m K_pm - c)||e||^2`` outside the
    ball ``delta_e``; both brackets ``>= 1`` gives ``K_dm = 1 - F_m + c`` and
    ``K_pm = (1 + c) / Lambda_m``. ``K_dm = 0`` is returned when friction alone covers
    the bracket: then any positive ``K_d`` satisfies (31).
    """
    if not (math.isfinite(delta_e) and delta_e > 0.0):
        raise GainDesignError(f"delta_e: must be a finite number > 0, got {delta_e!r}")
    if not Lambda_m > 0.0:
        raise GainDesignError(f"Lambda: smallest eigenvalue must be > 0, got {Lambda_m!r}")
    c = _follower_c(variant, M_M, L1_M, V_M, J_M) / delta_e
    K_d_m = max(1.0 - F_m + c, 0.0)
    K_p_m = (1.0 + c) / Lambda_m
    return FollowerDesign(variant, delta_e, c, K_p_m, K_d_m)


def virtual_ball_radius(L1: Array, L2: Array, V_M: float, *, variant: Variant = "corrected",
                        J_M: float | None = None) -> float | None:
    """Smallest ``delta_v`` for which (15) gives (18) with these gains; ``None`` if none.

    From (15), ``dV_v <= -||e_v||^2 - ||z||^2`` once ``r = ||(e_v, z)|| >= delta_v`` needs
    ``L1m - 1/2 - lam L1M / 4 - 3v/(2r) >= 1`` and ``(L2m - L1M/(2 lam) - 3v/r)/2 >= 1``
    for some ``lam > 0``, with ``v = V_M`` (paper) or ``J_M V_M`` (corrected).
    """
    require_definite_Vv(L2)
    v = _speed(variant, V_M, J_M)
    L1m, L1M = _min_max_eig(np.asarray(L1, dtype=float))
    L2m, _ = _min_max_eig(np.asarray(L2, dtype=float))
    lam = np.union1d(LAMBDA_GRID, [2.0 * L1m / L1M])  # the paper's choice lambda = 2/ell
    d1 = L1m - 1.5 - lam * L1M / 4.0
    d2 = L2m - 2.0 - L1M / (2.0 * lam)
    ok = (d1 > 0.0) & (d2 > 0.0)
    if not np.any(ok):
        return None
    radius = np.maximum(1.5 * v / d1[ok], 3.0 * v / d2[ok])
    return float(np.min(radius))


def follower_ball_radius(K_p: Array, K_d: Array, Lambda: Array, L1: Array, *, M_M: float,
                         F_m: float, variant: Variant = "corrected", V_M: float = 0.0,
                         J_M: float | None = None) -> float | None:
    """Smallest ``delta_e`` for which (31) gives ``dV_e <= -||(e, s)||^2``; ``None`` if none."""
    margin = min(F_m + _min_max_eig(np.asarray(K_d, dtype=float))[0] - 1.0,
                 _min_max_eig(np.asarray(Lambda, dtype=float))[0]
                 * _min_max_eig(np.asarray(K_p, dtype=float))[0] - 1.0)
    if margin <= 0.0:
        return None
    L1_M = _min_max_eig(np.asarray(L1, dtype=float))[1]
    return _follower_c(variant, M_M, L1_M, V_M, J_M) / margin
