"""The controller's safety layer as pure functions: hold, watchdog, latched safe stop.

A missing or non-finite leader sample is counted and the last valid one is held. After
``timeout`` seconds without a valid sample the follower enters safe mode, latched until
a reset: ``tau = g(q) - d dq``, a damped stop against gravity. The state is a record
(:func:`watchdog_dtype`); :class:`armsync.controller.SyncController` and the compiled
realistic loop call the same functions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba.extending import register_jitable

from armsync.linalg import scale, sub
from armsync.models.base import Array


def watchdog_dtype(n: int) -> np.dtype:
    """Fields of the watchdog: the held sample, its time, safe-mode entry, counters."""
    return np.dtype([("last_qm", "f8", (n,)), ("has_last", "b1"), ("last_valid_t", "f8"),
                     ("safe_since", "f8"), ("missed", "i8"), ("steps", "i8")])


def new_watchdog(n: int) -> np.ndarray:
    """A fresh watchdog record: nothing held, not in safe mode."""
    W = np.zeros(1, watchdog_dtype(n))
    W["last_valid_t"] = math.nan
    W["safe_since"] = math.nan
    return W


@register_jitable
def watchdog(W: Any, t: float, q_m: Array, present: bool, timeout: float) -> tuple[bool, bool]:
    """Take the leader sample ``q_m`` (``present`` false: nothing arrived) at ``t``.

    Returns ``(run_law, entered)``: whether the laws run on the held sample
    ``W["last_qm"]``, and whether safe mode was entered at this call.
    """
    W["steps"] += 1
    valid = present
    if present:
        for i in range(len(q_m)):
            valid = valid and np.isfinite(q_m[i])
    if valid:
        W["last_qm"][:] = q_m
        W["has_last"], W["last_valid_t"] = True, t
    else:
        W["missed"] += 1
    entered = False
    if np.isnan(W["safe_since"]) and (not W["has_last"] or t - W["last_valid_t"] > timeout):
        W["safe_since"] = t
        entered = True
    return bool(np.isnan(W["safe_since"]) and W["has_last"]), entered


@register_jitable
def safe_stop_torque(g: Array, dq: Array, damping: float) -> Array:
    """The safe-mode torque ``g(q) - d dq``: hold against gravity, brake the joints."""
    return sub(g, scale(damping, dq))


@register_jitable
def all_finite(v: Array) -> bool:
    """Whether every entry of ``v`` is finite."""
    for i in range(len(v)):
        if not np.isfinite(v[i]):
            return False
    return True
