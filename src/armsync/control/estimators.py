r"""Leader-velocity sources for the follower: the alternatives to the virtual manipulator.

Each source turns the measured leader position ``x_m = d_m(q_m)`` (sampled every ``h``
seconds) into a reference ``(x_ref, v_ref, a_ref)`` for the follower law
:func:`armsync.control.follower.reference_follower_torque`. Gains follow one stated rule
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
    saturated at ``V_SAT`` and ``A_SAT`` against peaking. This is also the structure of the
    model-free leader observer of the Rodriguez-Angeles & Nijmeijer controller-observer
    scheme; its specific gains are not reproduced here (their paper is not at hand).
``virtual-manipulator``
    The paper's scheme (:mod:`armsync.control.virtual`): ``x_ref = x_v``,
    ``v_ref = dx_v`` (19), ``a_ref = (L1^2 - L2) e_v + L1 L2 z`` (the known part (24)).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from armsync.config import SOURCES
from armsync.errors import InputError
from armsync.models.base import Array

SourceName = Literal["virtual-manipulator", "oracle", "finite-difference", "dirty-derivative",
                     "high-gain-observer"]
#: Saturation of the observer's velocity [m/s] and acceleration [m/s^2] estimates.
V_SAT = 2.0
A_SAT = 20.0


class Estimator:
    """A leader-velocity source fed with measured positions at sample times."""

    def __init__(self, name: SourceName, omega: float, x0: Array) -> None:
        if name not in SOURCES or name == "virtual-manipulator":
            raise InputError(f"follower_control.velocity_source: {name!r} is not an estimator")
        self.name, self.omega = name, float(omega)
        n = x0.size
        self.x_prev = x0.copy()
        self.t_prev: float | None = None
        self.v = np.zeros(n)
        self.a = np.zeros(n)
        self.x_hat = x0.copy()
        self.v_true_prev: Array | None = None

    def update(self, t: float, x_m: Array, v_true: Array | None = None
               ) -> tuple[Array, Array, Array]:
        """``(x_ref, v_ref, a_ref)`` after the sample ``x_m`` at ``t``."""
        h = 0.0 if self.t_prev is None else t - self.t_prev
        self.t_prev = t
        w = self.omega
        if self.name == "oracle":
            assert v_true is not None
            a = np.zeros_like(x_m) if self.v_true_prev is None or h <= 0 else \
                (v_true - self.v_true_prev) / h
            self.v_true_prev = v_true.copy()
            return x_m, v_true, a
        if self.name == "high-gain-observer":
            if h > 0:
                e = x_m - self.x_hat
                x_new = self.x_hat + h * (self.v + 3.0 * w * e)
                v_new = self.v + h * (self.a + 3.0 * w * w * e)
                a_new = self.a + h * (w**3 * e)
                self.x_hat = x_new
                self.v = np.clip(v_new, -V_SAT, V_SAT)
                self.a = np.clip(a_new, -A_SAT, A_SAT)
            return x_m, self.v.copy(), self.a.copy()
        if h > 0:
            quotient = (x_m - self.x_prev) / h
            if self.name == "finite-difference":
                self.v = quotient
            else:  # dirty derivative, exact discretization of omega / (s + omega)
                self.v = self.v + (1.0 - math.exp(-w * h)) * (quotient - self.v)
        self.x_prev = x_m.copy()
        return x_m, self.v.copy(), np.zeros_like(x_m)


def bandwidth_of(L2: Array) -> float:
    """The rule for every source's gains: the virtual manipulator's ``sqrt(L2_m)``."""
    return float(math.sqrt(np.min(np.linalg.eigvalsh(L2))))
