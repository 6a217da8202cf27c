"""Small algebra on tuples for compiled rigid-body code: 3-vectors and row-major 3x3 9-tuples.

Tuples stay in registers inside numba code (no allocation), which the passes of
:mod:`armsync.models.chain` rely on. ``w`` arrays are a pass's per-joint workspace rows.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable


@register_jitable
def vec(a, k):  # noqa: ANN001, ANN202
    """Row ``k`` of an ``(n, 3)`` array as a 3-tuple."""
    return (a[k, 0], a[k, 1], a[k, 2])


@register_jitable
def mat(A, k):  # noqa: ANN001, ANN202
    """``A[k]`` of an ``(n, 3, 3)`` array as a row-major 9-tuple."""
    return (A[k, 0, 0], A[k, 0, 1], A[k, 0, 2], A[k, 1, 0], A[k, 1, 1], A[k, 1, 2],
            A[k, 2, 0], A[k, 2, 1], A[k, 2, 2])


@register_jitable
def mat2(A):  # noqa: ANN001, ANN202
    """A ``(3, 3)`` array as a row-major 9-tuple."""
    return (A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2])


@register_jitable
def get3(w, k, o):  # noqa: ANN001, ANN202
    """``w[k, o:o+3]`` as a 3-tuple."""
    return (w[k, o], w[k, o + 1], w[k, o + 2])


@register_jitable
def get9(w, k, o):  # noqa: ANN001, ANN202
    """``w[k, o:o+9]`` as a 9-tuple."""
    return (w[k, o], w[k, o + 1], w[k, o + 2], w[k, o + 3], w[k, o + 4], w[k, o + 5],
            w[k, o + 6], w[k, o + 7], w[k, o + 8])


@register_jitable
def put3(w, k, o, a):  # noqa: ANN001, ANN202
    """``w[k, o:o+3] = a``."""
    w[k, o] = a[0]
    w[k, o + 1] = a[1]
    w[k, o + 2] = a[2]


@register_jitable
def put9(w, k, o, A):  # noqa: ANN001, ANN202
    """``w[k, o:o+9] = A``."""
    for r in range(9):
        w[k, o + r] = A[r]


@register_jitable
def add(a, b):  # noqa: ANN001, ANN202
    """``a + b``."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@register_jitable
def sub(a, b):  # noqa: ANN001, ANN202
    """``a - b``."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@register_jitable
def scale(a, s):  # noqa: ANN001, ANN202
    """``s a``."""
    return (a[0] * s, a[1] * s, a[2] * s)


@register_jitable
def axpy(s, a, b):  # noqa: ANN001, ANN202
    """``s a + b``."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@register_jitable
def dot(a, b):  # noqa: ANN001, ANN202
    """``a . b``."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@register_jitable
def cross(a, b):  # noqa: ANN001, ANN202
    """``a x b``."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@register_jitable
def mv(A, x):  # noqa: ANN001, ANN202
    """``A x``."""
    return (A[0] * x[0] + A[1] * x[1] + A[2] * x[2],
            A[3] * x[0] + A[4] * x[1] + A[5] * x[2],
            A[6] * x[0] + A[7] * x[1] + A[8] * x[2])


@register_jitable
def mtv(A, x):  # noqa: ANN001, ANN202
    """``A^T x``."""
    return (A[0] * x[0] + A[3] * x[1] + A[6] * x[2],
            A[1] * x[0] + A[4] * x[1] + A[7] * x[2],
            A[2] * x[0] + A[5] * x[1] + A[8] * x[2])


@register_jitable
def mm(A, B):  # noqa: ANN001, ANN202
    """``A B``."""
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
            A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])


@register_jitable
def mmt(A, B):  # noqa: ANN001, ANN202
    """``A B^T``."""
    return (A[0] * B[0] + A[1] * B[1] + A[2] * B[2], A[0] * B[3] + A[1] * B[4] + A[2] * B[5],
            A[0] * B[6] + A[1] * B[7] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[1] + A[5] * B[2], A[3] * B[3] + A[4] * B[4] + A[5] * B[5],
            A[3] * B[6] + A[4] * B[7] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[1] + A[8] * B[2], A[6] * B[3] + A[7] * B[4] + A[8] * B[5],
            A[6] * B[6] + A[7] * B[7] + A[8] * B[8])


@register_jitable
def rodrigues(a, angle):  # noqa: ANN001, ANN202
    """Rotation by ``angle`` about the unit axis ``a``: ``I + s [a]x + (1 - c) [a]x^2``."""
    c = np.cos(angle)
    s = np.sin(angle)
    t = 1.0 - c
    x, y, z = a
    return (t * x * x + c, t * x * y - s * z, t * x * z + s * y,
            t * x * y + s * z, t * y * y + c, t * y * z - s * x,
            t * x * z - s * y, t * y * z + s * x, t * z * z + c)


@register_jitable
def inertia_times(m, h, Ib, vl, va):  # noqa: ANN001, ANN202
    """``Y v`` for the world inertia ``(m, h, Ib)``: ``(m v_l + w x h, Ib w + h x v_l)``."""
    return add(scale(vl, m), cross(va, h)), add(mv(Ib, va), cross(h, vl))


# -- workspace: one row of _NW floats per joint ------------------------------------------
