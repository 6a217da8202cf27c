"""The follower's control beyond its gains: the model it believes, and adaptation.

:func:`controller_model` builds the model of ``[follower_control.model]``;
:class:`AdaptationSettings` holds ``[follower_control.adaptation]``, the gains of the
adaptive law (:mod:`armsync.control.adaptive`) and the box of its projection,
relative to the controller's model ``theta_0`` so that one set of numbers suits
parameters of very different sizes (inertias of 0.1-100 kg m^2, gravity terms of 1000 N m).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from armsync.models.base import ArmModel, Array

#: The adaptive law's reference acceleration: the follower law whose Eq. 24-25 it takes.
FEEDFORWARD = {"none": "paper", "virtual": "virtual-ff", "oracle": "oracle-ff"}


def _number(value: Any, name: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    if value < 0 or (positive and value == 0):
        raise ValueError(f"{name}: must be {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


def sub_table(cls: type, value: Any, name: str) -> Any:
    """A sub-table of a config table (``[follower_control.adaptation]``) as ``cls``.

    ``value`` is a dict of the TOML table, or already a ``cls``.

    Raises
    ------
    ValueError
        An unknown key (named, with the known ones) or a value that is not a table.
    """
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"{name}: expected a table")
    known = [f.name for f in dataclasses.fields(cls)]
    bad = sorted(set(value) - set(known))
    if bad:
        raise ValueError(f"{name}.{bad[0]}: unknown key; expected one of {', '.join(known)}")
    return cls(**value)


@dataclass(frozen=True)
class AdaptationSettings:
    """Gains of (A1)-(A2) of :mod:`armsync.control.adaptive`.

    Parameters
    ----------
    gamma : float or list of float
        Relative adaptation rate per parameter: ``Gamma = diag(gamma_i theta_0i^2)``
        (``friction_bound^2`` in place of ``theta_0i^2`` for a Coulomb level the model
        has as 0). One number for all, three for the groups (inertia, gravity,
        friction), or one per parameter. The default adapts the gravity terms fastest:
        a gravity error is a bias the follower holds for the whole run.
    sigma : float
        sigma-modification: the estimate leaks towards ``theta_0`` at this rate [1/s];
        0 is the plain Slotine-Li law.
    dead_zone : float
        ``|s|`` [m/s] at or below which the estimate is frozen; 0 is none.
    bounds : list of 2 float
        The projection box: each parameter within these multiples of ``theta_0``.
    friction_bound : float
        Upper bound of a Coulomb level [N m] the controller's model has as 0 (its lower
        bound is 0); 0 leaves it at 0 (not adapted).
    feedforward : {"none", "virtual", "oracle"}
        The reference acceleration of the ``"paper"``, ``"virtual-ff"`` (adds
        ``L1 dx_v``) or ``"oracle-ff"`` law (adds the true ``L1 dx_m``: simulation and
        diagnosis only; with it the reference is exact and the estimate converges on an
        exciting path, docs/robustness.md).
    """

    gamma: Any = (0.01, 0.3, 0.01)
    sigma: float = 0.0
    dead_zone: float = 0.0
    bounds: tuple[float, ...] = (0.25, 4.0)
    friction_bound: float = 0.0
    feedforward: str = "none"

    def __post_init__(self) -> None:
        p = "follower_control.adaptation"
        for name in ("sigma", "dead_zone", "friction_bound"):
            _number(getattr(self, name), f"{p}.{name}")
        if self.feedforward not in FEEDFORWARD:
            raise ValueError(f"{p}.feedforward: expected one of {', '.join(FEEDFORWARD)}, "
                             f"got {self.feedforward!r}")
        b = self.bounds
        if not isinstance(b, list | tuple) or len(b) != 2:
            raise ValueError(f"{p}.bounds: expected 2 numbers [low, high], got {b!r}")
        lo, hi = (_number(v, f"{p}.bounds", positive=True) for v in b)
        if not lo <= 1.0 <= hi:
            raise ValueError(f"{p}.bounds: must hold the model's value: low <= 1 <= high, "
                             f"got {list(b)}")
        object.__setattr__(self, "bounds", (lo, hi))
        gam = self.gamma if isinstance(self.gamma, list | tuple) else [self.gamma]
        vals = tuple(_number(v, f"{p}.gamma") for v in gam)
        object.__setattr__(self, "gamma", vals[0] if len(vals) == 1 and
                           not isinstance(self.gamma, list | tuple) else vals)

    def box(self, theta0: Array, coulomb: Array) -> tuple[Array, Array]:
        """``(theta_lo, theta_hi)``: ``bounds`` times ``theta_0``.

        Coulomb levels (``coulomb`` marks them) at 0 get ``[0, friction_bound]``.
        """
        a, b = theta0 * self.bounds[0], theta0 * self.bounds[1]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        free = coulomb & (theta0 == 0.0)
        hi[free] = self.friction_bound
        return lo, hi

    def gain(self, theta0: Array, group: Array, coulomb: Array) -> Array:
        """``Gamma`` (diagonal, ``p x p``) for the model's ``theta_0`` and its groups."""
        p, k = theta0.size, np.size(self.gamma)
        if k == 3 and p != 3:
            gam = np.asarray(self.gamma, dtype=float)[np.asarray(group, dtype=np.intp)]
        elif k in (1, p):
            gam = np.broadcast_to(np.asarray(self.gamma, dtype=float), (p,))
        else:
            raise ValueError(f"follower_control.adaptation.gamma: expected 1, 3 (inertia, "
                             f"gravity, friction) or {p} numbers (one per parameter), got {k}")
        size = np.where(coulomb & (theta0 == 0.0), self.friction_bound, np.abs(theta0))
        return np.diag(gam * size**2)


#: The follower's dynamic parameters a drawn ``error`` perturbs (``Planar2`` names): every
#: mass, inertia, centre-of-mass distance, motor friction and motor constant; not the
#: link lengths, gear ratios, gravity or the plant-only friction and payload.
PLANAR2_ERROR_FIELDS = ("l1", "l2", "m_l1", "m_l2", "I_l1", "I_l2", "m_m2", "I_m1", "I_m2",
                        "F_m1", "F_m2", "k_t1", "k_t2", "k_v1", "k_v2")


def drawn_error(follower: ArmModel, size: float, seed: int) -> dict[str, Any]:
    """Overrides multiplying each dynamic parameter by ``1 + u``, ``u ~ U(-size, size)``.

    ``Planar2``: the fields :data:`PLANAR2_ERROR_FIELDS`; URDF arms: ``mass_scale`` per
    joint's body. The draw is ``numpy.random.default_rng(seed)``, in that order.
    """
    rng = np.random.default_rng(seed)
    if hasattr(follower, "mass_scale"):
        model: Any = follower.model  # type: ignore[attr-defined]
        names = [str(model.names[j]) for j in range(1, model.njoints)]
        base = follower.mass_scale
        return {"mass_scale": {name: (base.get(name, 1.0) if isinstance(base, dict) else base)
                               * (1.0 + rng.uniform(-size, size)) for name in names}}
    return {name: getattr(follower, name) * (1.0 + rng.uniform(-size, size))
            for name in PLANAR2_ERROR_FIELDS}


def controller_model(follower: ArmModel, overrides: dict[str, Any]) -> ArmModel:
    """The follower model the controller believes: ``follower`` with ``overrides``.

    Two keys are not fields of the arm: ``error = p`` multiplies every dynamic parameter
    by a factor drawn in ``[1 - p, 1 + p]`` (:func:`drawn_error`) with ``error_seed``
    (default 0); the other keys then replace values as written.

    Raises
    ------
    ValueError
        Naming ``follower_control.model.<key>`` for an unknown key or a bad value.
    """
    if not overrides:
        return follower
    values = dict(overrides)
    size, seed = values.pop("error", 0.0), values.pop("error_seed", 0)
    if isinstance(size, bool) or not isinstance(size, int | float) or not 0.0 <= size < 1.0:
        raise ValueError(f"follower_control.model.error: expected a number in [0, 1), "
                         f"got {size!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"follower_control.model.error_seed: expected an integer >= 0, "
                         f"got {seed!r}")
    names = {f.name for f in dataclasses.fields(follower) if f.init}  # type: ignore[arg-type]
    for key in values:
        if key not in names or key == "model":
            raise ValueError(f"follower_control.model.{key}: unknown key; expected keys of "
                             f"[follower], error or error_seed: {', '.join(sorted(names))}")
    if size > 0.0:
        values = {**drawn_error(follower, float(size), seed), **values}
    for key, value in values.items():
        if isinstance(value, list) and key not in ("joint_friction", "armature", "coulomb",
                                                   "stribeck"):
            values[key] = tuple(value)
    try:
        return dataclasses.replace(follower, **values)  # type: ignore[type-var]
    except (TypeError, ValueError) as exc:
        msg = str(exc).removeprefix(f"{type(follower).__name__}.")
        raise ValueError(f"follower_control.model.{msg}") from None
