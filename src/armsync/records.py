"""Parameter and state records whose compiled type does not carry the arms' sizes.

The laws read their gains and state by name (``P["K_p"]``) from one-element structured
arrays (:mod:`armsync.control.params`). numba types such a record by its dtype, and a
dtype holds the shape of every field: a 6 x 6 ``K_p`` and a 7 x 7 one are two types, so
every kernel compiled again for every pair of arm sizes (100 to 180 s each for the URDF
kernels, most of the test suite's time). :func:`new_records` makes the one-element arrays,
aligned; :func:`size_free` views one as a :class:`SizeFreeRecords` (an ``ndarray`` subclass: numpy
and every Python caller see a plain structured array), which numba types as
:class:`SizeFreeType`: the field names and kinds only, with the offsets and shapes read at
run time from a header. One compile then serves every size. The URDF arms' loops take
their records so (:func:`armsync.fast.family.compiled_records`); the two-link arms' keep
the sized records, whose static 2 x 2 shapes their closed-form terms unroll.

Inside compiled code ``R[0]`` is ``R`` itself (one element), and ``R["name"]`` is
the field: a float, an int or a bool for a scalar, a C-contiguous view for a vector or a
matrix (writes land in the array); ``R["name"] = value`` sets a field (a vector or a
matrix is copied in).
"""

from __future__ import annotations

import operator
from typing import Any

import numpy as np
from numba import types
from numba.core import cgutils
from numba.core.imputils import impl_ret_borrowed
from numba.extending import (
    NativeValue,
    intrinsic,
    make_attribute_wrapper,
    models,
    overload,
    register_jitable,
    register_model,
    typeof_impl,
    unbox,
)
from numba.np.arrayobj import populate_array

__all__ = ["SizeFreeRecords", "SizeFreeType", "aligned", "new_records", "new_records_from",
           "size_free"]

#: Field kinds: a float, an int or a bool scalar, a float vector, a float matrix.
_F8, _I8, _B1, _VEC, _MAT = "f8", "i8", "b1", "vec", "mat"


def _fields(dtype: np.dtype) -> list[tuple[str, np.dtype, int]]:
    """``(name, type, byte offset)`` of each field of a structured dtype."""
    names, fields = dtype.names, dtype.fields
    if names is None or fields is None:
        raise ValueError(f"records: {dtype} is not a structured dtype")
    return [(name, fields[name][0], int(fields[name][1])) for name in names]


def aligned(dtype: np.dtype) -> np.dtype:
    """``dtype`` with its fields aligned (8-byte fields at multiples of 8 bytes)."""
    return np.dtype([(name, sub) for name, sub, _ in _fields(dtype)], align=True)


def _kind(sub: np.dtype) -> str:
    """The kind of one field, or a ValueError for one compiled code cannot read."""
    base, nd = sub.base, len(sub.shape)
    if nd == 0 and base == np.float64:
        return _F8
    if nd == 0 and base == np.int64:
        return _I8
    if nd == 0 and base == np.bool_:
        return _B1
    if base == np.float64 and nd in (1, 2):
        return _VEC if nd == 1 else _MAT
    raise ValueError(f"records: a field of type {sub} is not supported (f8, i8, b1 scalars, "
                     "f8 vectors and matrices)")


def _layout(dtype: np.dtype) -> tuple[tuple[str, str], ...]:
    """``((name, kind), ...)``: what the compiled type knows of a record."""
    return tuple((name, _kind(sub)) for name, sub, _ in _fields(dtype))


_HEADERS: dict[np.dtype, np.ndarray] = {}


def _header(dtype: np.dtype) -> np.ndarray:
    """Rows ``[offset, rows, cols]`` per field: offsets in items of 8 bytes (bytes for b1)."""
    head = _HEADERS.get(dtype)
    if head is None:
        fields = _fields(dtype)
        head = np.zeros((len(fields), 3), np.int64)
        for k, (_, sub, offset) in enumerate(fields):
            head[k, 0] = offset if _kind(sub) == _B1 else offset // 8
            head[k, 1:1 + len(sub.shape)] = sub.shape
        head.setflags(write=False)
        _HEADERS[dtype] = head
    return head


class SizeFreeRecords(np.ndarray):
    """A one-element structured array whose compiled type is :class:`SizeFreeType`."""

    #: numba's dispatcher types an ndarray subclass as a plain ndarray, by a cache keyed on
    #: the dtype, unless the class says so: then it asks :func:`_typeof_records`. Without
    #: it a plain record array of a dtype seen before would be taken for a SizeFreeRecords.
    __numba_no_subtype_ndarray__ = True

    def __reduce__(self) -> Any:  # a plain copy of the data; the views are made again
        return (new_records_from, (self.view(np.ndarray).copy(),))


def parts_of(records: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(as float64, as int64, as bytes, header)`` of a one-element aligned record array.

    What compiled code reads: views of the same memory, kept on a :class:`SizeFreeRecords`
    (made once). Also for a plain ndarray: numba's dispatcher may type one as
    :class:`SizeFreeType` when a :class:`SizeFreeRecords` of the same dtype was seen first
    (its type cache is keyed on the dtype); the same memory then reads the same.
    """
    cache = records.__dict__ if isinstance(records, SizeFreeRecords) else {}
    parts = cache.get("_parts")
    if parts is None:
        raw = records.view(np.ndarray)
        parts = cache["_parts"] = (raw.view(np.float64), raw.view(np.int64), raw.view(np.uint8),
                                   _header(raw.dtype))
    return parts


def new_records(dtype: np.dtype, like: np.ndarray | None = None) -> np.ndarray:
    """A zeroed one-element record array of ``dtype``, aligned (size-free if ``like`` is).

    Aligned, so that :func:`size_free` can make it size-free for compiled code at no cost.
    """
    out = np.zeros(1, aligned(dtype))
    return size_free(out) if isinstance(like, SizeFreeRecords) else out


def size_free(records: np.ndarray) -> SizeFreeRecords:
    """``records`` (a one-element aligned record array) as a :class:`SizeFreeRecords`: a view."""
    dt = records.dtype
    if dt.names is None or records.shape != (1,) or not dt.isalignedstruct:
        raise ValueError(f"size_free: expected a one-element aligned record array, got {dt} "
                         f"of shape {records.shape}")
    _layout(dt)  # a ValueError now for a field compiled code cannot read
    if dt.itemsize % 8:
        raise ValueError(f"size_free: an itemsize of {dt.itemsize} bytes is not a multiple of 8")
    return records if isinstance(records, SizeFreeRecords) else records.view(SizeFreeRecords)


def new_records_from(values: np.ndarray) -> SizeFreeRecords:
    """A :class:`SizeFreeRecords` holding a copy of the one-element structured array ``values``."""
    out = size_free(new_records(values.dtype))
    for name, _, _ in _fields(values.dtype):
        out[name] = values[name]
    return out


class SizeFreeType(types.Type):
    """The compiled type of a :class:`SizeFreeRecords`: field names and kinds, no sizes."""

    def __init__(self, layout: tuple[tuple[str, str], ...]) -> None:
        self.layout = layout
        self.slots = {name: (k, kind) for k, (name, kind) in enumerate(layout)}
        super().__init__(name=f"SizeFreeRecords({', '.join(f'{n}:{k}' for n, k in layout)})")


_F_ARR = types.Array(types.float64, 1, "C")
_I_ARR = types.Array(types.int64, 1, "C")
_U_ARR = types.Array(types.uint8, 1, "C")
_HEAD = types.Array(types.int64, 2, "C", readonly=True)


@register_model(SizeFreeType)
class _RecordsModel(models.StructModel):
    def __init__(self, dmm: Any, fe_type: Any) -> None:
        super().__init__(dmm, fe_type, [("f", _F_ARR), ("i", _I_ARR), ("u", _U_ARR),
                                        ("head", _HEAD)])


for _member in ("f", "i", "u", "head"):
    make_attribute_wrapper(SizeFreeType, _member, _member)


_FALLBACK = typeof_impl.dispatch(np.ndarray)
_TYPES: dict[np.dtype, SizeFreeType] = {}


@typeof_impl.register(SizeFreeRecords)
def _typeof_records(val: Any, c: Any) -> Any:
    if val.dtype.names is None or val.shape != (1,):  # a field's view, or a slice
        return _FALLBACK(val, c)
    typ = _TYPES.get(val.dtype)
    if typ is None:
        typ = _TYPES[val.dtype] = SizeFreeType(_layout(val.dtype))
    return typ


@unbox(SizeFreeType)
def _unbox_records(typ: Any, obj: Any, c: Any) -> NativeValue:
    fn = c.pyapi.unserialize(c.pyapi.serialize_object(parts_of))
    parts = c.pyapi.call_function_objargs(fn, [obj])
    rec = cgutils.create_struct_proxy(typ)(c.context, c.builder)
    failed = cgutils.alloca_once_value(c.builder, cgutils.false_bit)
    with cgutils.if_likely(c.builder, cgutils.is_not_null(c.builder, parts)):
        for k, (name, ty) in enumerate((("f", _F_ARR), ("i", _I_ARR), ("u", _U_ARR),
                                        ("head", _HEAD))):
            item = c.pyapi.tuple_getitem(parts, k)
            native = c.unbox(ty, item)
            setattr(rec, name, native.value)
            with c.builder.if_then(native.is_error):
                c.builder.store(cgutils.true_bit, failed)
        c.pyapi.decref(parts)
    with c.builder.if_then(cgutils.is_null(c.builder, parts)):
        c.builder.store(cgutils.true_bit, failed)
    return NativeValue(rec._getvalue(), is_error=c.builder.load(failed))


@intrinsic
def _matrix(typingctx: Any, flat: Any, rows: Any, cols: Any) -> Any:
    """A C-contiguous ``rows x cols`` view of the float vector ``flat`` (no copy)."""
    ret = types.Array(flat.dtype, 2, "C")

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        a = context.make_array(sig.args[0])(context, builder, args[0])
        out = context.make_array(ret)(context, builder)
        r = context.cast(builder, args[1], sig.args[1], types.intp)
        k = context.cast(builder, args[2], sig.args[2], types.intp)
        shape = cgutils.pack_array(builder, [r, k])
        strides = cgutils.pack_array(builder, [builder.mul(k, a.itemsize), a.itemsize])
        populate_array(out, data=a.data, shape=shape, strides=strides, itemsize=a.itemsize,
                       meminfo=a.meminfo, parent=a.parent)
        return impl_ret_borrowed(context, builder, ret, out._getvalue())

    return ret(flat, rows, cols), codegen


@register_jitable
def _vector(R, slot):  # noqa: ANN001, ANN202
    """The vector field in row ``slot`` of the header: a view."""
    o = R.head[slot, 0]
    return R.f[o:o + R.head[slot, 1]]


@register_jitable
def _matrix_field(R, slot):  # noqa: ANN001, ANN202
    """The matrix field in row ``slot`` of the header: a view."""
    o, rows, cols = R.head[slot, 0], R.head[slot, 1], R.head[slot, 2]
    return _matrix(R.f[o:o + rows * cols], rows, cols)  # type: ignore[call-arg]


@overload(operator.getitem)
def _getitem(R, key):  # noqa: ANN001, ANN202 (numba compares these names to the impls')
    if not isinstance(R, SizeFreeType):
        return None
    if isinstance(key, types.Integer):  # R[0]: the one record is the array itself
        return lambda R, key: R
    if not isinstance(key, types.StringLiteral):
        return None
    slot, kind = R.slots[key.literal_value]
    if kind == _F8:
        return lambda R, key: R.f[R.head[slot, 0]]
    if kind == _I8:
        return lambda R, key: R.i[R.head[slot, 0]]
    if kind == _B1:
        return lambda R, key: R.u[R.head[slot, 0]] != 0
    if kind == _VEC:
        return lambda R, key: _vector(R, slot)
    return lambda R, key: _matrix_field(R, slot)


@overload(operator.setitem)
def _setitem(R, key, value):  # noqa: ANN001, ANN202 (as _getitem)
    if not isinstance(R, SizeFreeType) or not isinstance(key, types.StringLiteral):
        return None
    slot, kind = R.slots[key.literal_value]
    if kind == _F8:
        def set_f8(R, key, value):  # noqa: ANN001, ANN202
            R.f[R.head[slot, 0]] = value
        return set_f8
    if kind == _I8:
        def set_i8(R, key, value):  # noqa: ANN001, ANN202
            R.i[R.head[slot, 0]] = value
        return set_i8
    if kind == _B1:
        def set_b1(R, key, value):  # noqa: ANN001, ANN202
            R.u[R.head[slot, 0]] = 1 if value else 0
        return set_b1
    if kind == _VEC:
        def set_vec(R, key, value):  # noqa: ANN001, ANN202
            _vector(R, slot)[:] = value
        return set_vec

    def set_mat(R, key, value):  # noqa: ANN001, ANN202
        _matrix_field(R, slot)[:, :] = value
    return set_mat
