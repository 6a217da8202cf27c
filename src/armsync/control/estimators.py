r"""Leader-velocity sources for the follower: the alternatives to the virtual manipulator.

Each source turns the measured leader position ``x_m = d_m(q_m)`` (sampled every ``h``
seconds) into a reference ``(x_ref, v_ref, a_ref)`` for the follower law
:func:`armsync.control.sync.reference_law`. Gains follow one stated rule
(:func:`bandwidth_of`): every filter gets the virtual manipulator's natural frequency
``omega = sqrt(L2_m)`` (1 rad/s in the paper), so the comparison is at equal bandwidth.

``oracle``
    The true leader velocity (an upper bound on any estimator); ``a_ref`` is the backward
    difference of the true velocity.
``finite-difference``
    ``v = (x_k - x_{k-1}) / h``; ``a_ref = 0``.
``dirty-derivative``
    ``v = omega s / (s + omega) x``, exactly discretized (zero-order hold on the
    difference quotient); ``a_ref = 0``.
``high-gain-observer``
    Third-order linear observer driven by the position error, poles at ``-omega``
    (``epsilon = 1/omega``): ``x' = v + 3 omega e``, ``v' = a + 3 omega^2 e``,
    ``a' = omega^3 e``, ``e = x_m - x``; forward Euler per sample; ``v`` and ``a``
    saturated at ``V_SAT`` and ``A_SAT`` against peaking.
``rodriguez-nijmeijer``
    The model-based joint-space observer of Rodriguez-Angeles & Nijmeijer, with its own
    record and law in :mod:`armsync.control.rn_observer` (it needs the leader's model).
``virtual-manipulator``
    The paper's scheme (:mod:`armsync.control.virtual`): ``x_ref = x_v``,
    ``v_ref = dx_v`` (19), ``a_ref = (L1^2 - L2) e_v + L1 L2 z`` (the known part (24)).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numba.extending import register_jitable

from armsync.config.scenario import SOURCES
from armsync.errors import InputError
from armsync.models.base import Array
from armsync.records import new_records

SourceName = Literal["virtual-manipulator", "oracle", "finite-difference", "dirty-derivative",
                     "high-gain-observer", "rodriguez-nijmeijer"]
#: Saturation of the observer's velocity [m/s] and acceleration [m/s^2] estimates.
V_SAT = 2.0
A_SAT = 20.0
#: Codes of the sources inside compiled code (``SOURCES`` names them; 0 is the scheme's).
SOURCE_CODES = {name: i for i, name in enumerate(SOURCES)}
ORACLE, FINITE_DIFFERENCE, DIRTY_DERIVATIVE, HIGH_GAIN_OBSERVER = (
    SOURCE_CODES["oracle"], SOURCE_CODES["finite-difference"], SOURCE_CODES["dirty-derivative"],
    SOURCE_CODES["high-gain-observer"])


def estimator_dtype(n: int) -> np.dtype:
    """Fields of an estimator's state (every source uses some of them)."""
    return np.dtype([("kind", "i8"), ("omega", "f8"), ("t_prev", "f8"), ("x_prev", "f8", (n,)),
                     ("v", "f8", (n,)), ("a", "f8", (n,)), ("x_hat", "f8", (n,)),
                     ("v_true_prev", "f8", (n,)), ("has_v_true", "b1"),
                     ("leader_torque", "i8")])


def new_estimator(name: str, omega: float, x0: Array) -> np.ndarray:
    """A fresh estimator record for the source ``name`` at the leader position ``x0``."""
    if name not in SOURCES or name in ("virtual-manipulator", "rodriguez-nijmeijer"):
        raise InputError(f"follower_control.velocity_source: {name!r} is not an estimator "
                         "of positions x_m (rodriguez-nijmeijer: control.rn_observer)")
    E = new_records(estimator_dtype(x0.size))
    E["kind"], E["omega"], E["t_prev"] = SOURCE_CODES[name], float(omega), math.nan
    E["x_prev"], E["x_hat"] = x0, x0
    return E


@register_jitable
def estimator_update(E: Any, t: float, x_m: Array, v_true: Array
                     ) -> tuple[Array, Array, Array]:
    """``(x_ref, v_ref, a_ref)`` after the sample ``x_m`` at ``t``; ``E`` updated (pure law).

    ``v_true`` (the true leader velocity) is read by the oracle only.
    """
    n = len(x_m)
    h = 0.0 if np.isnan(E["t_prev"]) else t - E["t_prev"]
    E["t_prev"] = t
    w, kind = E["omega"], E["kind"]
    x = np.empty(n)
    for i in range(n):
        x[i] = x_m[i]
    if kind == ORACLE:
        a = np.zeros(n)
        v = np.empty(n)
        for i in range(n):
            if E["has_v_true"] and h > 0:
                a[i] = (v_true[i] - E["v_true_prev"][i]) / h
            v[i] = v_true[i]
        E["v_true_prev"][:] = v
        E["has_v_true"] = True
        return x, v, a
    if kind == HIGH_GAIN_OBSERVER:
        if h > 0:
            for i in range(n):
                e = x[i] - E["x_hat"][i]
                x_new = E["x_hat"][i] + h * (E["v"][i] + 3.0 * w * e)
                v_new = E["v"][i] + h * (E["a"][i] + 3.0 * w * w * e)
                a_new = E["a"][i] + h * (w**3 * e)
                E["x_hat"][i] = x_new
                E["v"][i] = min(max(v_new, -V_SAT), V_SAT)
                E["a"][i] = min(max(a_new, -A_SAT), A_SAT)
        return x, E["v"].copy(), E["a"].copy()
    if h > 0:
        for i in range(n):
            quotient = (x[i] - E["x_prev"][i]) / h
            if kind == FINITE_DIFFERENCE:
                E["v"][i] = quotient
            else:  # dirty derivative, exact discretization of omega / (s + omega)
                E["v"][i] = E["v"][i] + (1.0 - math.exp(-w * h)) * (quotient - E["v"][i])
    E["x_prev"][:] = x
    return x, E["v"].copy(), np.zeros(n)


class Estimator:
    """A leader-velocity source fed with measured positions at sample times.

    A thin holder of the record of :func:`new_estimator` around
    :func:`estimator_update`, for use from Python.
    """

    def __init__(self, name: SourceName, omega: float, x0: Array) -> None:
        self.name, self.omega = name, float(omega)
        self.state = new_estimator(name, omega, np.asarray(x0, dtype=float))

    def update(self, t: float, x_m: Array, v_true: Array | None = None
               ) -> tuple[Array, Array, Array]:
        """``(x_ref, v_ref, a_ref)`` after the sample ``x_m`` at ``t``."""
        if self.name == "oracle" and v_true is None:
            raise InputError("the oracle source needs the true leader velocity")
        v = np.zeros_like(x_m) if v_true is None else np.asarray(v_true, dtype=float)
        return estimator_update(self.state[0], t, np.asarray(x_m, dtype=float), v)


def bandwidth_of(L2: Array) -> float:
    """The rule for every source's gains: the virtual manipulator's ``sqrt(L2_m)``."""
    return float(math.sqrt(np.min(np.linalg.eigvalsh(L2))))
