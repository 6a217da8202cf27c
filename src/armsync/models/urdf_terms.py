r"""The term functions of URDF arms on arrays: what the compiled loop calls instead of Pinocchio.

A :class:`~armsync.models.pinocchio_arm.PinocchioArm` in rows of the pose becomes one
:class:`UrdfArrays` (:func:`urdf_arrays`): its kinematic chain and inertias as Pinocchio
holds them (:func:`armsync.models.chain.chain_of`), its coordinate rows, reference
rotation, armature and friction. The functions here have the form every arm family gives
:func:`armsync.loop.compose.make_loop` (``kinematics``, ``terms``, ``joint_terms``,
``accel``, ``singularity``, ``regressor``), as :mod:`armsync.models.planar2`'s do for two-link arms:
rigid-body algorithms of :mod:`armsync.models.chain` (equal to Pinocchio's to 1e-12,
tests/test_chain.py) composed with the pose coordinates of :mod:`armsync.models.pose`. They
hold no law and no second copy of a model term: the numpy path's
:meth:`PinocchioArm.terms` is the same composition on Pinocchio's own calls.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba.extending import register_jitable

from armsync.models import chain as ch
from armsync.models.base import Array
from armsync.models.chain_aba import aba
from armsync.models.chain_regressor import slotine_li_regressor
from armsync.models.friction import coulomb_stribeck
from armsync.models.pose import (
    Rows,
    coordinate_kinematics,
    coordinate_terms,
    screened_singularity,
)


class UrdfArrays(NamedTuple):
    """A URDF arm as arrays (numba takes it as one argument; every arm has one type).

    The arm's armature (rotor inertia) is the chain's, where Pinocchio's own goes: on
    ``M``'s diagonal (:func:`armsync.models.chain.mass_matrix`), as
    :meth:`PinocchioArm.mass_matrix` adds it. ``threshold`` is the scenario's
    ``simulation.singular_threshold``: the singularity
    measure is exact below it and a cheap bound above it
    (:func:`~armsync.models.pose.screened_singularity`).
    """

    chain: ch.Chain
    R_ref: Array
    rows: Rows
    F: Array
    F_c: Array
    F_s: Array
    v_s: float
    eps: float
    threshold: float


def has_arrays(arm: Any) -> str:
    """Why ``arm`` has no :class:`UrdfArrays` form ("" when it has one)."""
    if type(arm).__name__ != "PinocchioArm":
        return f"{type(arm).__name__} is not a URDF arm"
    if arm.coordinate_rows is None:
        return f"coordinates {arm.coordinates!r} are not rows of the pose"
    try:
        ch.chain_of(arm.model, arm.frame_id)
    except ValueError as exc:
        return str(exc)
    return ""


def urdf_arrays(arm: Any, threshold: float) -> UrdfArrays:
    """The arrays of a :class:`~armsync.models.pinocchio_arm.PinocchioArm` in pose rows.

    Raises ValueError for an arm without them (:func:`has_arrays` says why).
    """
    reason = has_arrays(arm)
    if reason:
        raise ValueError(reason)
    F_c, F_s = arm.friction_levels
    chain = ch.chain_of(arm.model, arm.frame_id)
    # the rotor inertia on M's diagonal, where Pinocchio's own armature goes (crba, rnea)
    chain = chain._replace(armature=np.ascontiguousarray(
        chain.armature + np.asarray(arm.armature_vector, dtype=float)))
    return UrdfArrays(chain,
                      np.ascontiguousarray(arm.reference_rotation, dtype=float),
                      np.ascontiguousarray(arm.coordinate_rows, dtype=np.int64),
                      np.ascontiguousarray(arm.friction_matrix(None), dtype=float),
                      np.ascontiguousarray(F_c, dtype=float),
                      np.ascontiguousarray(F_s, dtype=float), float(arm.stribeck_velocity),
                      float(arm.friction_smoothing), float(threshold))


@register_jitable
def friction(F_c: Array, F_s: Array, v_s: float, eps: float, dq: Array) -> Array:
    """The Coulomb/Stribeck torque opposing ``dq`` (:meth:`PinocchioArm.friction_torque`).

    (The arm's levels as arguments, not the whole :class:`UrdfArrays`: numba counts the
    references of every array of a tuple it passes.)
    """
    f = np.zeros(len(dq))
    for i in range(len(dq)):
        if F_c[i] != 0.0 or F_s[i] != 0.0:  # none: no exp, no tanh
            f[i] = coulomb_stribeck(F_c[i], F_s[i], v_s, eps, dq[i])
    return f


@register_jitable
def kinematics(c: UrdfArrays, q: Array) -> tuple[Array, Array]:
    """``(x, J)``: the coordinates and their analytical Jacobian at ``q``."""
    H, J6 = ch.frame_jacobian(c.chain, q)
    return coordinate_kinematics(H, J6, c.R_ref, c.rows)


@register_jitable
def terms(c: UrdfArrays, q: Array, dq: Array) -> tuple[Array, Array, Array, Array, Array,
                                                        Array, Array]:
    """``(x, J, dJ, M, C, F, g)`` at ``(q, dq)`` in one pass over the joints."""
    H, J6, dJ6, M, C, g = ch.all_terms(c.chain, q, dq)
    x, J, dJ = coordinate_terms(H, J6, dJ6, dq, c.R_ref, c.rows)
    return x, J, dJ, M, C, c.F, g


@register_jitable
def joint_terms(c: UrdfArrays, q: Array, dq: Array) -> tuple[Array, Array, Array, Array,
                                                              Array]:
    """``(M, C, F, g, f)``: the plant's terms of Eq. (1) and the friction beyond it."""
    return (ch.mass_matrix(c.chain, q), ch.coriolis_matrix(c.chain, q, dq), c.F,
            ch.gravity(c.chain, q), friction(c.F_c, c.F_s, c.v_s, c.eps, dq))


@register_jitable
def accel(c: UrdfArrays, q: Array, dq: Array, tau: Array) -> Array:
    """The plant, Eq. (1), solved for ``ddq`` by the articulated-body algorithm.

    ``M ddq + C dq + g = tau - f - F dq`` (the friction ``f`` beyond Assumption 1 and the
    viscous ``F dq`` moved to the torque side) is what
    :func:`armsync.models.chain_aba.aba` solves, in O(n) and without forming ``M``;
    :func:`armsync.models.opspace.forward_dynamics` on :func:`joint_terms` is the same equation
    by the mass matrix (tests/test_chain_aba.py: to 1e-10).
    """
    f = friction(c.F_c, c.F_s, c.v_s, c.eps, dq)
    rhs = np.empty(len(q))
    for i in range(len(q)):
        acc = tau[i] - f[i]
        for j in range(len(q)):
            acc -= c.F[i, j] * dq[j]
        rhs[i] = acc
    return aba(c.chain, q, dq, rhs)  # (1)


@register_jitable
def singularity(c: UrdfArrays, q: Array) -> float:
    """The arm's singularity measure, exact below ``c.threshold`` (screened above it)."""
    H, J6 = ch.frame_jacobian(c.chain, q)
    return screened_singularity(H, J6, c.R_ref, c.rows, c.threshold)


@register_jitable
def singularity_and_jacobian(c: UrdfArrays, q: Array) -> tuple[float, Array]:
    """``(singularity(c, q), J)`` from one evaluation of the frame Jacobian."""
    H, J6 = ch.frame_jacobian(c.chain, q)
    return (screened_singularity(H, J6, c.R_ref, c.rows, c.threshold),
            coordinate_kinematics(H, J6, c.R_ref, c.rows)[1])


@register_jitable
def regressor(c: UrdfArrays, q: Array, dq: Array, v: Array, a: Array
              ) -> tuple[Array, Array]:
    """``(Y, known)``, ``Y theta + known = M a + C(q, dq) v + F v + g`` (the adaptive law's).

    :meth:`PinocchioArm.regressor` on arrays: ``Y`` over Pinocchio's inertial parameters
    (:func:`armsync.models.chain_regressor.slotine_li_regressor`), ``known`` the rotor
    inertia and the viscous friction, which the law does not estimate.
    """
    Y = slotine_li_regressor(c.chain, q, dq, v, a)
    known = np.empty(len(q))
    for i in range(len(q)):
        acc = c.chain.armature[i] * a[i]
        for j in range(len(q)):
            acc += c.F[i, j] * v[j]
        known[i] = acc
    return Y, known

