"""Size-free records (:mod:`armsync.records`): one compile for every size, writes land."""

from __future__ import annotations

import pickle

import numba
import numpy as np
import pytest

from armsync.records import SizeFreeRecords, aligned, new_records, parts_of, size_free


def _dtype(n: int) -> np.dtype:
    return np.dtype([("K", "f8", (n, n)), ("on", "b1"), ("count", "i8"), ("x", "f8", (n,)),
                     ("t", "f8")])


@numba.njit
def _step(R, e):  # noqa: ANN001, ANN202
    P = R[0]  # the one record: the array itself
    y = P["K"] @ e if P["on"] else P["x"].copy()
    P["t"] = P["t"] + 0.5
    P["count"] += 1
    P["on"] = not P["on"]
    P["x"] = y  # a vector field set as a whole
    P["K"][0, 0] = -1.0  # a matrix field is a view: the write lands
    P["K"] = P["K"] * 1.0  # and set as a whole
    return y


def _fresh(n: int) -> SizeFreeRecords:
    R = size_free(new_records(_dtype(n)))
    R["K"] = np.arange(n * n, dtype=float).reshape(n, n)
    R["on"], R["count"], R["x"], R["t"] = True, 3, 2.0, 1.0
    return R


@pytest.mark.parametrize("n", [2, 5])
def test_compiled_fields_read_and_write_the_array(n: int) -> None:
    R, e = _fresh(n), np.arange(1.0, n + 1.0)
    K = R["K"][0].copy()
    y = _step(R, e)
    np.testing.assert_array_equal(y, K @ e)
    np.testing.assert_array_equal(R["x"][0], K @ e)
    assert R["t"][0] == 1.5 and R["count"][0] == 4 and not R["on"][0]
    assert R["K"][0, 0, 0] == -1.0 and R["K"][0, 0, 1] == K[0, 1]
    np.testing.assert_array_equal(_step(R, e), K @ e)  # "on" false: x itself
    assert R["on"][0] and R["count"][0] == 5


def test_one_compile_serves_every_size() -> None:
    """The sizes are not in the type: a 2-, 3- and 7-wide record share one signature."""
    kernel = numba.njit(_step.py_func)
    for n in (2, 3, 7):
        kernel(_fresh(n), np.ones(n))
    assert len(kernel.signatures) == 1
    # a plain record array of a dtype seen as a SizeFreeRecords reads the same (numba's type cache
    # is keyed on the dtype: it may take either type)
    plain = new_records(_dtype(3))
    plain["K"], plain["on"] = np.eye(3), True
    np.testing.assert_array_equal(kernel(plain, np.arange(3.0)), np.arange(3.0))
    assert plain["count"][0] == 1 and not plain["on"][0]


def test_a_pickled_record_is_a_copy_that_still_compiles() -> None:
    R = _fresh(3)
    parts_of(R)  # the cached views must not travel
    Q = pickle.loads(pickle.dumps(R))
    assert isinstance(Q, SizeFreeRecords) and Q.dtype == R.dtype
    _step(Q, np.ones(3))
    assert Q["count"][0] == 4 and R["count"][0] == 3  # Q's own memory


def test_a_record_like_a_size_free_one_is_size_free() -> None:
    assert isinstance(new_records(_dtype(2), like=_fresh(2)), SizeFreeRecords)
    assert not isinstance(new_records(_dtype(2), like=np.zeros(1, _dtype(2))), SizeFreeRecords)


def test_records_compiled_code_cannot_read_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="aligned"):
        size_free(np.zeros(1, _dtype(2)))  # numpy's packed layout: offsets not of 8 bytes
    with pytest.raises(ValueError, match="one-element"):
        size_free(np.zeros(2, aligned(_dtype(2))))
    with pytest.raises(ValueError, match="not supported"):
        size_free(new_records(np.dtype([("idx", "i8", (3,))])))
