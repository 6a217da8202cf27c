r"""Building a Pinocchio model and its inertial parameters: scaling, payload, regressor.

Plain functions of a Pinocchio ``Model`` (and a scratch ``Data``), used by
:class:`armsync.models.pinocchio_arm.PinocchioArm`: loading and reducing the chain
(:func:`load_chain`), checking scenario numbers (:func:`per_joint`,
:func:`friction_levels`), and the inertial parameters. The model is changed only while
the arm is built (:func:`scale_masses`, :func:`add_payload`); afterwards it is constant.

The rigid-body dynamics are linear in the ten inertial parameters of each body [2]_,

.. math::
    \theta_j = (m, m c_x, m c_y, m c_z, I_{xx}, I_{xy}, I_{yy}, I_{xz}, I_{yz}, I_{zz})_j

(Pinocchio's order of ``Inertia.toDynamicParameters``; the rotational inertia is about
the origin of the joint frame, not the centre of mass). Pinocchio's
``computeJointTorqueRegressor`` gives :math:`R(q, w, a)` with
:math:`R \theta = M(q) a + C(q, w) w + g(q)`; the Slotine–Li form [3]_ needs
:math:`C(q, \dot q) v` for two different velocities. For the Christoffel matrix,
:math:`C(q, \dot q) v = \Gamma(q)(\dot q, v)` is symmetric bilinear, so polarization gives

.. math::
    Y(q, \dot q, v, a) = R(q, 0, a) + \tfrac14 \bigl(R(q, \dot q + v, 0)
                         - R(q, \dot q - v, 0)\bigr)

(gravity cancels in the difference).

References
----------
.. [1] J. Carpentier et al., "The Pinocchio C++ library", IEEE/SICE SII, 2019.
.. [2] C. G. Atkeson, C. H. An, J. M. Hollerbach, "Estimation of inertial parameters of
   manipulator loads and links", Int. J. Robotics Research 5(3), 1986.
.. [3] J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators",
   Int. J. Robotics Research 6(3), 1987.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from armsync.models.base import Array

__all__ = ["add_payload", "dynamic_parameters", "friction_levels", "load_chain",
           "nonnegative", "per_joint", "scale_masses", "slotine_li_regressor"]


def per_joint(value: Any, n: int, name: str) -> Array:
    """One number or ``n`` of them, finite and >= 0, as ``n`` floats."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name}: expected one finite number >= 0 or {n} of them")
    return arr


def _as_float(value: Any) -> float:
    """``float(value)``, or NaN for anything that is not a number."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def nonnegative(value: Any, name: str) -> float:
    """``value`` as one finite float >= 0, else a ValueError starting with ``name``."""
    x = _as_float(value)
    if not math.isfinite(x) or x < 0.0:
        raise ValueError(f"{name}: expected one finite number >= 0, got {value!r}")
    return x


def friction_levels(coulomb: Any, stribeck: Any, stribeck_velocity: Any,
                    friction_smoothing: Any, n: int) -> tuple[Array, Array]:
    """Checked ``(F_c, F_s)`` of :func:`~armsync.models.friction.friction_vector`.

    ``stribeck=None`` means ``F_s = F_c`` (no Stribeck peak); the velocity and the
    smoothing are only checked (one finite number >= 0 each).
    """
    F_c = per_joint(coulomb, n, "coulomb")
    F_s = F_c.copy() if stribeck is None else per_joint(stribeck, n, "stribeck")
    nonnegative(stribeck_velocity, "stribeck_velocity")
    nonnegative(friction_smoothing, "friction_smoothing")
    return F_c, F_s


def load_chain(path: Path, locked: dict[str, float], urdf: str) -> Any:
    """The model of the URDF at ``path``, joints ``locked`` at their values (``urdf``: its name).

    Raises
    ------
    ValueError
        For an unknown joint in ``locked`` or a model with ``nq != nv``.
    """
    model = pin.buildModelFromUrdf(str(path))
    if locked:
        ids, q_ref = [], pin.neutral(model)
        for name, value in locked.items():
            if not model.existJointName(name):
                raise ValueError(f"lock_joints: no joint {name!r} in {urdf}")
            jid = model.getJointId(name)
            ids.append(jid)
            q_ref[model.joints[jid].idx_q] = float(value)
        model = pin.buildReducedModel(model, ids, q_ref)
    if model.nq != model.nv:
        raise ValueError(f"urdf: {urdf} has joints with nq != nv (continuous or "
                         "free joints); only revolute/prismatic chains are supported")
    return model


def _factor(value: Any, what: str) -> float:
    k = _as_float(value)
    if not math.isfinite(k) or k <= 0.0:
        raise ValueError(f"mass_scale: {what} must be a finite number > 0, got {value!r}")
    return k


def scale_masses(model: Any, mass_scale: Any) -> None:
    """Scale mass, first moment and rotational inertia of bodies, in place.

    ``mass_scale`` is one factor for every body or a dict ``{joint name: factor}`` (the
    body moved by that joint; unlisted joints keep 1). The centre of mass is unchanged:
    ``Inertia(k m, c, k I_c)``, so every inertial parameter of the body is scaled by ``k``.
    """
    if isinstance(mass_scale, dict):
        factors: dict[int, float] = {}
        for name, value in mass_scale.items():
            if not isinstance(name, str) or not model.existJointName(name):
                raise ValueError(f"mass_scale: no joint {name!r} in the (reduced) model")
            factors[model.getJointId(name)] = _factor(value, f"the factor of {name!r}")
    else:
        k = _factor(mass_scale, "the factor")
        factors = {j: k for j in range(1, model.njoints)}
    for j, k in factors.items():
        if k != 1.0:
            inertia = model.inertias[j]
            model.inertias[j] = pin.Inertia(k * inertia.mass, inertia.lever.copy(),
                                            k * inertia.inertia)


def add_payload(model: Any, frame_id: int, mass: Any, com: Any, inertia: Any) -> None:
    """Add a rigid payload to the body carrying frame ``frame_id``, in place.

    ``com`` is the payload's centre of mass in the frame's axes relative to its origin,
    ``inertia`` the principal moments about that point in the frame's axes. Nothing is
    added for ``mass = 0``; the arguments are checked in every case.
    """
    m = nonnegative(mass, "payload_mass")
    c = np.asarray(com, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError("payload_com: expected 3 finite numbers [m]")
    moments = np.asarray(inertia, dtype=float)
    if moments.shape != (3,) or not np.all(np.isfinite(moments)) or np.any(moments < 0):
        raise ValueError("payload_inertia: expected 3 finite numbers >= 0 [kg m^2]")
    if np.any(2.0 * moments > moments.sum() * (1.0 + 1e-12)):
        raise ValueError("payload_inertia: principal moments must satisfy the triangle "
                         f"inequality (each <= the sum of the other two), got {moments.tolist()}")
    if m == 0.0:
        return
    frame = model.frames[frame_id]
    body = frame.placement.act(pin.Inertia(m, c, np.diag(moments)))
    model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + body


def dynamic_parameters(model: Any) -> Array:
    """The ``10 n`` inertial parameters, bodies ``1..n`` in Pinocchio's order (module doc)."""
    return np.concatenate([np.array(model.inertias[j].toDynamicParameters(), dtype=float)
                           for j in range(1, model.njoints)])


def slotine_li_regressor(model: Any, data: Any, q: Array, dq: Array, v: Array,
                         a: Array) -> Array:
    r"""Regressor ``Y`` of shape ``(n, 10 n)`` of the rigid-body Slotine–Li form [3]_.

    .. math::
        Y(q, \dot q, v, a)\, \theta = M(q) a + C(q, \dot q) v + g(q)

    with the Christoffel ``C`` (no armature, no friction), built by polarization of
    ``computeJointTorqueRegressor`` (module docstring).
    """
    q, dq, v, a = (np.asarray(x, dtype=float) for x in (q, dq, v, a))
    zero = np.zeros(model.nv)
    Y = np.array(pin.computeJointTorqueRegressor(model, data, q, zero, a))
    plus = np.array(pin.computeJointTorqueRegressor(model, data, q, dq + v, zero))
    minus = np.array(pin.computeJointTorqueRegressor(model, data, q, dq - v, zero))
    Y += 0.25 * (plus - minus)
    return Y
