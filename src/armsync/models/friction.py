r"""Joint friction outside Assumption 1: Coulomb and Stribeck, smoothed (one law).

.. math::
    \tau_{f,i} = \bigl(F_{c,i} + (F_{s,i} - F_{c,i})\, e^{-(\dot q_i / v_s)^2}\bigr)
                 \tanh(\dot q_i / \varepsilon)

``F_c`` is the Coulomb (sliding) level, ``F_s`` the static (breakaway) level of the
Stribeck curve, ``v_s`` its velocity, and ``tanh(dq / eps)`` a smooth sign so that the
ODE plant stays integrable (``eps`` is the velocity below which the friction fades
linearly). This torque opposes motion; the plant subtracts it from the motor torque.
The paper's law cannot use it: Assumption 1 allows only ``f = F(x) dx``.

References
----------
.. [1] B. Armstrong-Hélouvry, P. Dupont, C. Canudas de Wit, "A survey of models,
   analysis tools and compensation methods for the control of machines with friction",
   Automatica 30(7), 1994.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from armsync.models.base import Array


@register_jitable
def smooth_sign(v: float, eps: float) -> float:
    """``tanh(v / eps)``, or ``sign(v)`` for ``eps = 0``."""
    if eps > 0.0:
        return math.tanh(v / eps)
    return 0.0 if v == 0.0 else math.copysign(1.0, v)


@register_jitable
def coulomb_stribeck(F_c: float, F_s: float, v_s: float, eps: float, v: float) -> float:
    """Friction torque of one joint at velocity ``v`` (pure, compiled)."""
    level = F_c
    if v_s > 0.0:
        level = F_c + (F_s - F_c) * math.exp(-(v / v_s) ** 2)
    return level * smooth_sign(v, eps)


def friction_vector(F_c: Array, F_s: Array, v_s: float, eps: float, dq: Array) -> Array:
    """:func:`coulomb_stribeck` of every joint (numpy, any number of joints)."""
    return np.array([coulomb_stribeck(float(F_c[i]), float(F_s[i]), v_s, eps, float(dq[i]))
                     for i in range(len(dq))])
