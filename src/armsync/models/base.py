r"""The interface every arm model implements.

A model is constant data plus pure functions of ``(q, dq)``; nothing is cached
between calls and no call depends on an earlier one.

The joint-space dynamics are

.. math:: M(q)\ddot q + C(q, \dot q)\dot q + F(q)\dot q + g(q) = \tau_q

which is Eq. (1) of [1]_ with the viscous friction of Assumption 1.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE
   Conference on Decision and Control, 2007.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from armsync.linalg import Array as Array  # the float-array type, defined with the algebra
from armsync.models.coordinates import components


@runtime_checkable
class ArmModel(Protocol):
    """Kinematics and joint-space dynamics of a fully actuated arm.

    All quantities are in SI units; angles in radians. A model may have an ``m``
    attribute, its number of operational coordinates (``m <= n``; ``n`` without it:
    :func:`coordinate_count`).
    """

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    def fk(self, q: Array) -> Array:
        """Direct kinematics ``x = d(q)``, Eq. (5)."""
        ...

    def jacobian(self, q: Array) -> Array:
        """Analytical Jacobian ``J(q)`` (``m x n``) with ``dx = J(q) dq``, Eq. (2)."""
        ...

    def jacobian_dot(self, q: Array, dq: Array) -> Array:
        """Time derivative of the Jacobian along ``dq``."""
        ...

    def mass_matrix(self, q: Array) -> Array:
        """Joint-space inertia matrix ``M(q)``, symmetric positive definite."""
        ...

    def coriolis_matrix(self, q: Array, dq: Array) -> Array:
        """Coriolis/centripetal matrix from the Christoffel symbols of ``M``."""
        ...

    def gravity(self, q: Array) -> Array:
        """Generalized gravity torques ``g(q)``."""
        ...

    def friction_matrix(self, q: Array) -> Array:
        """Viscous friction matrix ``F`` (joint space): friction torque ``F dq``."""
        ...

    def singularity_measure(self, q: Array) -> float:
        """Non-negative measure that is zero exactly at kinematic singularities."""
        ...

    def inverse_kinematics(self, x: Array) -> Array:
        """Joint positions reaching ``x``, on the arm's stated branch."""
        ...

    def reaches(self, x: Array) -> bool:
        """Whether ``x`` lies inside the arm's workspace."""
        ...

    def link_points(self, q: Array) -> Array:
        """Points of the arm as a polyline, for drawing: shape ``(k, 3)``, base frame.

        The first row is the base (the origin of the base frame), then the joint origins
        from the base outwards, and the last row is the tool point, whose coordinates are
        the position part of :meth:`fk`. Points that coincide for every ``q`` are given
        once. Planar arms give ``z = 0``.
        """
        ...


def coordinate_count(model: ArmModel) -> int:
    """``m``, the number of operational coordinates (``n`` for a model without ``m``)."""
    return int(getattr(model, "m", model.n))


def coordinate_groups(model: ArmModel) -> list[tuple[str, slice, str]]:
    """Groups of operational coordinates: ``(name, slice, unit)``, position first.

    Two-link and ``planar-xy`` arms have only a position; ``planar-xyphi`` arms and URDF
    arms whose coordinates include angles (``pose-zyx``, ``position-yaw``, a list with
    ``yaw``, ``pitch`` or ``roll``: :mod:`armsync.models.coordinates`) add an orientation
    group (angles in rad).
    """
    coords = getattr(model, "coordinates", None)
    m = coordinate_count(model)
    if coords == "planar-xyphi":
        return [("position", slice(0, 2), "m"), ("orientation", slice(2, 3), "rad")]
    if coords is None or coords == "planar-xy":
        return [("position", slice(0, m), "m")]

    k = sum(c in ("x", "y", "z") for c in components(coords))
    groups = [("position", slice(0, k), "m")] if k else []
    return groups + ([("orientation", slice(k, m), "rad")] if k < m else [])


def arm_kinematics(arm: ArmModel, q: Array) -> tuple[Array, Array]:
    """``(x, J)`` of any model: the ``kinematics`` term function of the numpy path."""
    return arm.fk(q), arm.jacobian(q)


def arm_dynamics(arm: ArmModel, q: Array, dq: Array) -> tuple[Array, ...]:
    """``(x, J, dJ, M, C, F, g)`` of any model: the ``dynamics`` term function.

    A model with a ``terms(q, dq)`` method (one pass of its library) is asked for all of
    them at once.
    """
    terms = getattr(arm, "terms", None)
    if terms is not None:
        return terms(q, dq)
    return (arm.fk(q), arm.jacobian(q), arm.jacobian_dot(q, dq), arm.mass_matrix(q),
            arm.coriolis_matrix(q, dq), arm.friction_matrix(q), arm.gravity(q))


def arm_joint_dynamics(arm: ArmModel, q: Array, dq: Array) -> tuple[Array, ...]:
    """``(M, C, F, g, f)`` of any model: what its plant, Eq. (1), needs (no kinematics).

    ``f`` is what the plant feels beyond (1): the joint friction outside Assumption 1
    (``arm.friction_torque(dq)``) and the joint stops (``arm.stop_torque(q, dq)``), each
    zero for a model without it. The plant subtracts it from the motor torque.
    """
    friction = getattr(arm, "friction_torque", None)
    stops = getattr(arm, "stop_torque", None)
    f = np.zeros(len(dq)) if friction is None else friction(dq)
    if stops is not None:
        f = f + stops(q, dq)
    return (arm.mass_matrix(q), arm.coriolis_matrix(q, dq), arm.friction_matrix(q),
            arm.gravity(q), f)


def arm_regressor(arm: ArmModel, q: Array, dq: Array, v: Array, a: Array
                  ) -> tuple[Array, Array]:
    """``(Y, known)`` of ``arm.regressor``: ``Y theta + known = M a + C(q, dq) v + F v + g``.

    For the adaptive law (:mod:`armsync.control.adaptive`); ``theta`` is
    ``arm.dynamic_parameters()``.
    """
    regressor = getattr(arm, "regressor", None)
    if regressor is None:
        raise TypeError(f"{type(arm).__name__} has no regressor for the adaptive law")
    return regressor(q, dq, v, a)


def torque_rating(arm: ArmModel) -> Array:
    """Each joint's torque rating [N m]; ``inf`` where none is given.

    ``arm.torque_rating`` (two-link arms), or the URDF ``effort`` limits of a Pinocchio
    model (0 there: none).
    """
    rating: Any = getattr(arm, "torque_rating", None)
    model: Any = getattr(arm, "model", None)
    if rating is None and hasattr(model, "effortLimit"):
        effort = np.array(model.effortLimit, dtype=np.float64)
        rating = np.where(effort > 0.0, effort, np.inf)
    return np.full(arm.n, np.inf) if rating is None else np.array(rating, dtype=np.float64)


def arm_singularity(arm: ArmModel, q: Array) -> float:
    """:meth:`ArmModel.singularity_measure`, as a term function."""
    return arm.singularity_measure(q)
