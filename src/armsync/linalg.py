"""Small dense linear algebra that every law is written in, compiled or not.

Each helper is plain numpy when called from Python (``sub(a, b)`` is ``a - b``,
``mv(A, v)`` is ``A @ v``). Under numba (:func:`numba.extending.overload`), vectors and
matrices whose size is known when the code is compiled (tuples, and the fixed-shape
fields of the parameter records) become tuples and every operation is unrolled into
scalar arithmetic, with no allocation: for the 2x2 to 6x6 matrices of arm control a
heap array or a BLAS call costs more than the arithmetic itself. Arrays whose size is
only known at run time fall back to loops over arrays.

These are not laws: they are the arithmetic the laws of :mod:`armsync.control` are
written in, so that one source runs in both worlds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import types
from numba.extending import overload
from numpy.typing import NDArray

#: A float array: every law's operands (re-exported by :mod:`armsync.models.base`).
Array = NDArray[np.floating[Any]]


# -- the Python meaning of each helper ------------------------------------------------
def add(a: Array, b: Array) -> Array:
    """``a + b`` (vectors or matrices)."""
    return a + b


def sub(a: Array, b: Array) -> Array:
    """``a - b``."""
    return a - b


def neg(a: Array) -> Array:
    """``-a``."""
    return -a


def scale(k: float, a: Array) -> Array:
    """``k * a`` for a scalar ``k``."""
    return k * a


def mv(A: Array, v: Array) -> Array:
    """``A @ v``."""
    return A @ v


def mtv(A: Array, v: Array) -> Array:
    """``A.T @ v``."""
    return A.T @ v


def mm(A: Array, B: Array) -> Array:
    """``A @ B``."""
    return A @ B


def tr(A: Array) -> Array:
    """``A.T``."""
    return A.T


def inv(A: Array) -> Array:
    """``A^-1``."""
    return np.linalg.inv(A)


def solve(A: Array, b: Array) -> Array:
    """``A^-1 b`` for a vector ``b``."""
    return np.linalg.solve(A, b)


def add_diag(A: Array, d: float) -> Array:
    """``A + d I``."""
    return A + d * np.eye(A.shape[0])


def sigma_min(A: Array) -> float:
    """Smallest singular value of the square matrix ``A``."""
    return float(np.linalg.svd(A, compute_uv=False)[-1])


def same(a: Array) -> Array:
    """``a`` itself (the identity, where a composition may convert instead)."""
    return a


def as_array(a: Array) -> Array:
    """``a`` as an array (a tuple vector is copied into one; an array is returned as is)."""
    return np.asarray(a)


def fresh(a: Array) -> Array:
    """A value of ``a`` that later writes to ``a`` cannot change (a copy; tuples as is)."""
    return np.array(a, dtype=float)


def vec2(a: float, b: float) -> Array:
    """The 2-vector ``(a, b)``."""
    return np.array((a, b))


def mat22(a: float, b: float, c: float, d: float) -> Array:
    """The 2x2 matrix ``((a, b), (c, d))``."""
    return np.array(((a, b), (c, d)))


# -- numba: static shapes become unrolled tuple code ------------------------------------
def static_shape(t: Any) -> tuple[int, ...] | None:
    """Static shape of a numba type (tuple or record field), or ``None``."""
    if isinstance(t, types.NestedArray):
        return tuple(t.shape)
    if isinstance(t, types.UniTuple):
        if isinstance(t.dtype, types.UniTuple):
            return (t.count, t.dtype.count)
        if isinstance(t.dtype, types.Number):
            return (t.count,)
    return None


def _at(name: str, t: Any, i: int, j: int | None = None) -> str:
    """Source of the element ``[i]`` or ``[i, j]`` of ``name`` of type ``t``."""
    if j is None:
        return f"{name}[{i}]"
    return f"{name}[{i}][{j}]" if isinstance(t, types.UniTuple) else f"{name}[{i}, {j}]"


def _vec_src(items: list[str]) -> str:
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def _compile(src: str, name: str = "impl", **env: Any) -> Any:
    scope: dict[str, Any] = {"np": np, **env}
    exec(src, scope)  # noqa: S102 - generated from static shapes only
    return scope[name]


def _elementwise(op: str, a: Any, b: Any) -> Any:
    sa, sb = static_shape(a), static_shape(b)
    shape = sa or sb
    if shape is None:
        return None
    if len(shape) == 1:
        items = [f"{_at('a', a, i)} {op} {_at('b', b, i)}" for i in range(shape[0])]
        return _compile(f"def impl(a, b):\n    return {_vec_src(items)}\n")
    rows = [_vec_src([f"{_at('a', a, i, j)} {op} {_at('b', b, i, j)}" for j in range(shape[1])])
            for i in range(shape[0])]
    return _compile(f"def impl(a, b):\n    return {_vec_src(rows)}\n")


@overload(add)
def _add(a, b):  # noqa: ANN001, ANN202
    return _elementwise("+", a, b) or (lambda a, b: a + b)


@overload(sub)
def _sub(a, b):  # noqa: ANN001, ANN202
    return _elementwise("-", a, b) or (lambda a, b: a - b)


@overload(neg)
def _neg(a):  # noqa: ANN001, ANN202
    return lambda a: scale(-1.0, a)  # exact: a product by -1 is a sign flip


@overload(scale)
def _scale(k, a):  # noqa: ANN001, ANN202
    s = static_shape(a)
    if s is None:
        return lambda k, a: k * a
    if len(s) == 1:
        items = [f"k * {_at('a', a, i)}" for i in range(s[0])]
        return _compile(f"def impl(k, a):\n    return {_vec_src(items)}\n")
    rows = [_vec_src([f"k * {_at('a', a, i, j)}" for j in range(s[1])]) for i in range(s[0])]
    return _compile(f"def impl(k, a):\n    return {_vec_src(rows)}\n")


def _loop_mv(A, v):  # noqa: ANN001, ANN202
    n, k = A.shape
    out = np.empty(n)
    for i in range(n):
        acc = 0.0
        for p in range(k):
            acc += A[i, p] * v[p]
        out[i] = acc
    return out


@overload(mv)
def _mv(A, v):  # noqa: ANN001, ANN202
    s = static_shape(A)
    if s is None:
        return _loop_mv
    items = [" + ".join(f"{_at('A', A, i, p)} * v[{p}]" for p in range(s[1]))
             for i in range(s[0])]
    return _compile(f"def impl(A, v):\n    return {_vec_src(items)}\n")


@overload(mtv)
def _mtv(A, v):  # noqa: ANN001, ANN202
    s = static_shape(A)
    if s is None:
        def impl(A, v):  # noqa: ANN001, ANN202
            k, n = A.shape
            out = np.zeros(n)
            for p in range(k):
                for i in range(n):
                    out[i] += A[p, i] * v[p]
            return out
        return impl
    items = [" + ".join(f"{_at('A', A, p, i)} * v[{p}]" for p in range(s[0]))
             for i in range(s[1])]
    return _compile(f"def impl(A, v):\n    return {_vec_src(items)}\n")


@overload(mm)
def _mm(A, B):  # noqa: ANN001, ANN202
    sa, sb = static_shape(A), static_shape(B)
    if sa is None or sb is None:
        def impl(A, B):  # noqa: ANN001, ANN202
            n, k = A.shape[0], A.shape[1]
            m = B.shape[1]
            out = np.zeros((n, m))
            for i in range(n):
                for p in range(k):
                    for j in range(m):
                        out[i, j] += A[i, p] * B[p, j]
            return out
        return impl
    rows = [_vec_src([" + ".join(f"{_at('A', A, i, p)} * {_at('B', B, p, j)}"
                                 for p in range(sa[1])) for j in range(sb[1])])
            for i in range(sa[0])]
    return _compile(f"def impl(A, B):\n    return {_vec_src(rows)}\n")


@overload(tr)
def _tr(A):  # noqa: ANN001, ANN202
    s = static_shape(A)
    if s is None:
        return lambda A: A.T
    rows = [_vec_src([_at("A", A, i, j) for i in range(s[0])]) for j in range(s[1])]
    return _compile(f"def impl(A):\n    return {_vec_src(rows)}\n")


@overload(add_diag)
def _add_diag(A, d):  # noqa: ANN001, ANN202
    s = static_shape(A)
    if s is None:
        return lambda A, d: A + d * np.eye(A.shape[0])
    rows = [_vec_src([_at("A", A, i, j) + (" + d" if i == j else "") for j in range(s[1])])
             for i in range(s[0])]
    return _compile(f"def impl(A, d):\n    return {_vec_src(rows)}\n")


def _lu_solve_into(a, b):  # noqa: ANN001, ANN202
    """Gaussian elimination with partial pivoting, in place on ``a`` (n x n), ``b`` (n x m)."""
    n = a.shape[0]
    m = b.shape[1]
    for c in range(n):
        piv = c
        best = abs(a[c, c])
        for r in range(c + 1, n):
            if abs(a[r, c]) > best:
                best, piv = abs(a[r, c]), r
        if piv != c:
            for j in range(n):
                a[c, j], a[piv, j] = a[piv, j], a[c, j]
            for j in range(m):
                b[c, j], b[piv, j] = b[piv, j], b[c, j]
        inv_p = 1.0 / a[c, c]
        for r in range(c + 1, n):
            f = a[r, c] * inv_p
            if f != 0.0:
                for j in range(c, n):
                    a[r, j] -= f * a[c, j]
                for j in range(m):
                    b[r, j] -= f * b[c, j]
    for c in range(n - 1, -1, -1):
        inv_p = 1.0 / a[c, c]
        for j in range(m):
            acc = b[c, j]
            for k in range(c + 1, n):
                acc -= a[c, k] * b[k, j]
            b[c, j] = acc * inv_p
    return b


def _to_array_src(name: str, t: Any, s: tuple[int, ...]) -> str:
    lines = [f"    {name}_ = np.empty(({s[0]}, {s[1]}))"]
    lines += [f"    {name}_[{i}, {j}] = {_at(name, t, i, j)}" for i in range(s[0])
              for j in range(s[1])]
    return "\n".join(lines) + "\n"


def _from_array_src(name: str, s: tuple[int, ...]) -> str:
    rows = [_vec_src([f"{name}[{i}, {j}]" for j in range(s[1])]) for i in range(s[0])]
    return _vec_src(rows)


@overload(inv)
def _inv(A):  # noqa: ANN001, ANN202
    from numba import njit

    s = static_shape(A)
    lu = njit(_lu_solve_into)
    if s is None:
        return lambda A: lu(A.copy(), np.eye(A.shape[0]))
    if s == (2, 2):
        a, b, c, d = (_at("A", A, i, j) for i in range(2) for j in range(2))
        return _compile(f"def impl(A):\n    det = {a} * {d} - {b} * {c}\n"
                        f"    return (({d} / det, -{b} / det), (-{c} / det, {a} / det))\n")
    src = ("def impl(A):\n" + _to_array_src("A", A, s)
           + f"    X = lu(A_, np.eye({s[0]}))\n    return {_from_array_src('X', s)}\n")
    return _compile(src, lu=lu)


@overload(solve)
def _solve(A, b):  # noqa: ANN001, ANN202
    from numba import njit

    s = static_shape(A)
    lu = njit(_lu_solve_into)
    if s is None:
        def impl(A, b):  # noqa: ANN001, ANN202
            n = A.shape[0]
            bb = np.empty((n, 1))
            for i in range(n):
                bb[i, 0] = b[i]
            return lu(A.copy(), bb)[:, 0].copy()
        return impl
    if s == (2, 2):  # Cramer's rule: the two-link arms' hot path
        a, bb, c, d = (_at("A", A, i, j) for i in range(2) for j in range(2))
        return _compile(f"def impl(A, b):\n    det = {a} * {d} - {bb} * {c}\n"
                        f"    return (({d} * b[0] - {bb} * b[1]) / det, "
                        f"({a} * b[1] - {c} * b[0]) / det)\n")
    n = s[0]
    src = ("def impl(A, b):\n" + _to_array_src("A", A, s) + f"    b_ = np.empty(({n}, 1))\n"
           + "".join(f"    b_[{i}, 0] = b[{i}]\n" for i in range(n))
           + "    x = lu(A_, b_)\n"
           + f"    return {_vec_src([f'x[{i}, 0]' for i in range(n)])}\n")
    return _compile(src, lu=lu)


@overload(sigma_min)
def _sigma_min(A):  # noqa: ANN001, ANN202
    return lambda A: singular_values(A)[-1]


@overload(fresh)
def _fresh(a):  # noqa: ANN001, ANN202
    s = static_shape(a)
    if isinstance(a, types.UniTuple):
        return lambda a: a
    if s is not None and len(s) == 1:
        return _compile(f"def impl(a):\n    return {_vec_src([f'a[{i}]' for i in range(s[0])])}\n")
    if s is not None:
        return _compile(f"def impl(a):\n    return {_from_array_src('a', s)}\n")
    return lambda a: a.copy()


@overload(same)
def _same(a):  # noqa: ANN001, ANN202
    return lambda a: a


@overload(as_array)
def _as_array(a):  # noqa: ANN001, ANN202
    if isinstance(a, types.Array):
        return lambda a: a

    def impl(a):  # noqa: ANN001, ANN202
        out = np.empty(len(a))
        for i in range(len(a)):
            out[i] = a[i]
        return out
    return impl


@overload(vec2)
def _vec2(a, b):  # noqa: ANN001, ANN202
    return lambda a, b: (a, b)


@overload(mat22)
def _mat22(a, b, c, d):  # noqa: ANN001, ANN202
    return lambda a, b, c, d: ((a, b), (c, d))


def put(dst: Array, v: Array) -> None:
    """``dst[:len(v)] = v``: store a vector (tuple or array) into the head of an array row."""
    dst[:len(v)] = v


@overload(put)
def _put(dst, v):  # noqa: ANN001, ANN202
    def impl(dst, v):  # noqa: ANN001, ANN202
        for i in range(len(v)):
            dst[i] = v[i]
    return impl


def singular_values(A: Array) -> Array:
    """Singular values of ``A``, largest first."""
    return np.linalg.svd(A, compute_uv=False)


@overload(singular_values)
def _singular_values(A):  # noqa: ANN001, ANN202
    s = static_shape(A)
    if s is None:
        return lambda A: np.linalg.svd(np.ascontiguousarray(A))[1]
    if s == (2, 2):  # closed form; sigma_min = |det| / sigma_max keeps its precision
        a, b, c, d = (_at("A", A, i, j) for i in range(2) for j in range(2))
        return _compile(
            f"def impl(A):\n    s1 = {a}**2 + {b}**2 + {c}**2 + {d}**2\n"
            f"    s2 = np.sqrt(({a}**2 + {b}**2 - {c}**2 - {d}**2)**2 "
            f"+ 4.0 * ({a} * {c} + {b} * {d})**2)\n"
            f"    hi = np.sqrt(0.5 * (s1 + s2))\n"
            f"    lo = abs({a} * {d} - {b} * {c}) / hi if hi > 0.0 else 0.0\n"
            "    out = np.empty(2)\n    out[0], out[1] = hi, lo\n    return out\n")
    return _compile("def impl(A):\n" + _to_array_src("A", A, s)
                    + "    return np.linalg.svd(A_)[1]\n")
