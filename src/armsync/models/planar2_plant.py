"""What the two-link plant feels beyond Eq. (1), and the regressor of its parameters.

Pure functions of the packed coefficient vector of :class:`armsync.models.planar2.Planar2`
(entries 10-21 here; 0-9 in :mod:`armsync.models.planar2`), compiled unchanged.

References
----------
.. [1] J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators",
   Int. J. Robotics Research 6(3), 1987.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import overload, register_jitable

from armsync.linalg import vec2
from armsync.models.base import Array
from armsync.models.friction import coulomb_stribeck, smooth_sign

_FC1, _FC2, _FS1, _FS2, _VS, _EPS = range(10, 16)
_Q1LO, _Q1HI, _Q2LO, _Q2HI, _KLIM, _DLIM = range(16, 22)
#: The dynamic parameters ``theta = c[2:12]`` the regressor multiplies, by name.
PARAMETERS = ("B11", "B12", "B22", "MLA", "G1", "G2", "F1", "F2", "F_c1", "F_c2")


@register_jitable
def friction_torque(c: Array, dq: Array) -> Array:
    """Coulomb and Stribeck joint friction (:mod:`armsync.models.friction`), plant only."""
    return vec2(coulomb_stribeck(c[_FC1], c[_FS1], c[_VS], c[_EPS], dq[0]),
                coulomb_stribeck(c[_FC2], c[_FS2], c[_VS], c[_EPS], dq[1]))


@register_jitable
def _stop(q: float, dq: float, lo: float, hi: float, k: float, d: float) -> float:
    """The reaction of a joint stop: a spring-damper while ``q`` is beyond ``[lo, hi]``."""
    if q > hi:
        return k * (q - hi) + d * dq
    if q < lo:
        return k * (q - lo) + d * dq
    return 0.0


@register_jitable
def limit_torque(c: Array, q: Array, dq: Array) -> Array:
    """The joint stops' torque (opposing penetration), plant only; zero inside the range."""
    return vec2(_stop(q[0], dq[0], c[_Q1LO], c[_Q1HI], c[_KLIM], c[_DLIM]),
                _stop(q[1], dq[1], c[_Q2LO], c[_Q2HI], c[_KLIM], c[_DLIM]))


def rows2(r1: tuple[float, ...], r2: tuple[float, ...]) -> Array:
    """The matrix with rows ``r1``, ``r2`` (a tuple of tuples when compiled)."""
    return np.array((r1, r2))


@overload(rows2)
def _rows2(r1, r2):  # noqa: ANN001, ANN202
    return lambda r1, r2: (r1, r2)


@register_jitable
def regressor(c: Array, q: Array, dq: Array, v: Array, a: Array) -> tuple[Array, Array]:
    """``(Y, known)``: ``Y theta + known = M a + C(q, dq) v + F v + g + F_c sgn(dq)``.

    The Slotine-Li regressor [1]_ of the parameters :data:`PARAMETERS` (``c[2:12]``),
    with the Christoffel ``C`` of :func:`coriolis_matrix` and the Coulomb level's
    smooth sign of :func:`friction_torque`; the Stribeck peak is not linear in its
    parameters and is left out. Nothing is known beyond ``theta``: ``known = 0``.
    """
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    sg1, sg2 = smooth_sign(dq[0], c[_EPS]), smooth_sign(dq[1], c[_EPS])
    y1 = 2.0 * c2 * a[0] + c2 * a[1] - s2 * (dq[1] * v[0] + (dq[0] + dq[1]) * v[1])
    y2 = c2 * a[0] + s2 * dq[0] * v[0]
    Y = rows2((a[0], a[1], 0.0, y1, c1, c12, v[0], 0.0, sg1, 0.0),
              (0.0, a[0], a[1], y2, 0.0, c12, 0.0, v[1], 0.0, sg2))
    return Y, vec2(0.0, 0.0)
