r"""The workspace map from the leader's operational space to the follower's (issue 15).

A ``[mapping]`` table (:mod:`armsync.config.mapping`) resolves to a constant affine map
``y = A x + o`` of the operational coordinates: ``A = blockdiag(diag(s) R, I)``
(position rows scaled and rotated, by any ``R`` for position-only coordinates and about
``z`` by ``psi`` otherwise; orientation rows as they are) and ``o = (offset, psi, 0, 0)``
(the yaw angle shifted by ``psi``). Its coefficients are
constant, so the mapped reference of the follower is

.. math::
    y_v = A x_v + o,\qquad \dot y_v = A \dot x_v,\qquad \ddot y_v = A \ddot x_v

for the virtual manipulator's ``x_v``, ``dx_v`` and the known part of its reference
acceleration. :func:`map_reference` is the only implementation: the follower side
(:func:`armsync.control.sync.sync_law`), and so every engine and
:class:`armsync.live.controller.SyncController`, forms its reference through it, and the
metrics compare ``x`` with the mapped leader through :func:`map_series`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import types
from numba.extending import overload, register_jitable

from armsync.linalg import add, mv
from armsync.models.base import Array
from armsync.records import new_records


def map_fields(n: int) -> list[tuple[Any, ...]]:
    """Fields of the map in a parameter record: ``map_on``, ``map_A`` (n x n), ``map_o``."""
    return [("map_on", "b1"), ("map_A", "f8", (n, n)), ("map_o", "f8", (n,))]


def map_record(A: Array, o: Array, on: bool) -> np.ndarray:
    """A one-element record with the fields of :func:`map_fields`."""
    P = new_records(np.dtype(map_fields(len(o))))
    P["map_on"], P["map_A"], P["map_o"] = on, A, o
    return P


def like(template: Array, v: Array) -> Array:
    """``v`` in the representation of ``template`` (compiled: a tuple or an array)."""
    return v


@overload(like)
def _like(template, v):  # noqa: ANN001, ANN202
    if isinstance(template, types.Array):
        def impl(template, v):  # noqa: ANN001, ANN202
            out = np.empty(len(v))
            for i in range(len(v)):
                out[i] = v[i]
            return out
        return impl
    return lambda template, v: v


@register_jitable
def map_reference(P: Any, x: Array, dx: Array, ddx: Array) -> tuple[Array, Array, Array]:
    """``(A x + o, A dx, A ddx)`` of the record's map (pure, compiled).

    ``map_on`` false (the identity map, every scenario without ``[mapping]``): the
    inputs themselves, bit for bit.
    """
    if not P["map_on"]:
        return x, dx, ddx
    A = P["map_A"]
    return (like(x, add(mv(A, x), P["map_o"])), like(dx, mv(A, dx)),
            like(ddx, mv(A, ddx)))


def map_series(P: Any, X: Array, dX: Array) -> tuple[Array, Array]:
    """:func:`map_reference` applied to each sample (row) of ``X``, ``dX``."""
    if not P["map_on"]:
        return X, dX
    Y, dY = np.empty_like(X), np.empty_like(dX)
    for k in range(X.shape[0]):
        Y[k], dY[k], _ = map_reference(P, X[k], dX[k], dX[k])
    return Y, dY
