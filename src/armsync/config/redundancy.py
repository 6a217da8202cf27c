"""Arms with different joint counts (``n != m``, issue 15): what a scenario may combine.

The leader (``n_m`` joints), the follower (``n`` joints) and the operational coordinates
(``m``, the same choice for both arms) need ``n_m >= m`` and ``n >= m``
(:func:`armsync.models.coordinates.check_joint_count` refuses fewer joints).

- A *recorded* leader with ``n_m > m`` runs its virtual manipulator, Eq. (10), with the
  damped pseudo-inverse of ``J_m(q_v)`` (``virtual.pinv_damping``); a *simulated* leader
  needs ``n_m = m`` (its tracker has no null-space law).
- A follower with ``n > m`` is redundant: its torque adds a null-space posture term
  through the dynamically consistent projector (:mod:`armsync.models.opspace`), with the gains
  of ``[follower_control.nullspace]`` (:class:`NullspaceSettings`).
- The continuous engine and the compiled loops cover ``n_m = n = m`` only (the paper's
  case); ``n != m`` runs in ``mode = "sampled"`` on the numpy path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from armsync.config.leader import joint_range
from armsync.models.base import Array, coordinate_count


def _nonneg(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or value < 0:
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class NullspaceSettings:
    """``[follower_control.nullspace]``: the posture law of a redundant follower.

    ``tau_0 = g(q) - K (q - posture) - D dq`` acts through ``I - J^T Jbar^T``
    (:func:`armsync.models.opspace.nullspace_torque`), so it moves the follower only in the
    null space of its task Jacobian.

    Parameters
    ----------
    K : float
        Posture stiffness [N m/rad].
    D : float
        Null-space damping [N m s/rad].
    posture : list of float or None
        The joint positions held in the null space [rad]; default: the follower's
        initial joint positions (the inverse kinematics of ``initial.x``).
    """

    K: float = 10.0
    D: float = 2.0
    posture: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        _nonneg(self.K, "follower_control.nullspace.K")
        _nonneg(self.D, "follower_control.nullspace.D")
        if self.posture is not None:
            p = np.asarray(self.posture, dtype=float) if isinstance(self.posture, list | tuple) \
                else None
            if p is None or p.ndim != 1 or not np.all(np.isfinite(p)):
                raise ValueError("follower_control.nullspace.posture: expected a list of "
                                 "finite joint positions [rad]")
            object.__setattr__(self, "posture", tuple(float(v) for v in p))

    def posture_of(self, q0: Array) -> Array:
        """The posture held: :attr:`posture`, or ``q0`` (the follower's initial joints)."""
        return np.asarray(q0 if self.posture is None else self.posture, dtype=float)


def square(sc: Any) -> bool:
    """Whether both arms of ``sc`` have as many joints as coordinates (the paper's case)."""
    return sc.leader.n == coordinate_count(sc.leader) == sc.follower.n


def check_dimensions(sc: Any) -> None:
    """What ``n != m`` arms need of the rest of the scenario ``sc`` (being built).

    Raises
    ------
    ValueError
        Naming the field: coordinates that differ between the arms, a simulated
        redundant leader, actuator vectors that fit neither arm,
        a posture of the wrong size.
    """
    m, m_f = coordinate_count(sc.leader), coordinate_count(sc.follower)
    if m_f != m:
        raise ValueError(f"follower.coordinates: {m_f} operational coordinates, the leader "
                         f"has {m}; choose the same coordinates for both arms")
    if square(sc):
        return
    if sc.recording is None and sc.leader.n != m:
        raise ValueError(f"leader.coordinates: a simulated leader needs as many joints as "
                         f"coordinates ({sc.leader.n} joints, {m} coordinates); choose "
                         f"{sc.leader.n} coordinates, or replay it as a recorded leader")
    if sc.leader.n != sc.follower.n:
        for name in ("torque_limit", "torque_rate_limit"):
            if np.atleast_1d(np.asarray(getattr(sc.actuators, name))).size != 1:
                raise ValueError(f"actuators.{name}: the arms have {sc.leader.n} and "
                                 f"{sc.follower.n} joints; give one number for all")
    fc, n_f = sc.follower_control, sc.follower.n
    if n_f > m and fc.law == "adaptive":
        raise ValueError(f"follower_control.law: 'adaptive' covers followers with as many "
                         f"joints as coordinates; this one has {n_f} joints in {m} coordinates")
    if n_f > m and sc.safety.dls_threshold > 0:
        raise ValueError("safety.dls_threshold: the damped inverse covers n = m followers; a "
                         f"redundant one ({n_f} joints, {m} coordinates) takes Jbar undamped")
    if sc.leader.n != m and fc.velocity_source == "rodriguez-nijmeijer":
        raise ValueError(f"follower_control.velocity_source: 'rodriguez-nijmeijer' needs a "
                         f"leader with as many joints as coordinates ({sc.leader.n}, {m})")
    posture = sc.follower_control.nullspace.posture
    if posture is not None and len(posture) != sc.follower.n:
        raise ValueError(f"follower_control.nullspace.posture: expected {sc.follower.n} "
                         f"joint positions, got {len(posture)}")
    if posture is not None:
        lo, hi = joint_range(sc.follower)
        out = np.flatnonzero((np.asarray(posture) < lo) | (np.asarray(posture) > hi))
        if out.size:
            j = int(out[0])
            raise ValueError(f"follower_control.nullspace.posture: joint {j + 1}: "
                             f"{posture[j]:g} rad is outside the follower's joint range "
                             f"[{lo[j]:.4g}, {hi[j]:.4g}] (its limits; -+2 pi for a joint "
                             "without)")


def virtual_start(sc: Any, q_m0: Array | None = None) -> Array:
    """``q_v(0)``: the IK of ``initial.x_v``, from the leader's ``q_m(0)`` if it is redundant.

    A leader with more joints than coordinates has a family of configurations for each
    ``x_v``; starting the search at the leader's own keeps the copy on its branch.
    """
    x_v = np.asarray(sc.initial.x_v)
    if q_m0 is None and sc.recording is not None:  # the controller: the recording's start
        q_m0 = np.asarray(sc.recording.data.q[0])
    if q_m0 is not None and sc.leader.n > coordinate_count(sc.leader):
        return sc.leader.inverse_kinematics(x_v, q0=q_m0)
    return sc.leader.inverse_kinematics(x_v)
