"""The controller's safety layer as pure functions: hold, watchdog, latched safe stop.

A missing or non-finite leader sample is counted and the last valid one is held. The
follower enters safe mode, latched until a reset, when there has been no valid sample
for ``timeout`` seconds (counted from the first call if none ever came), when more
consecutive samples than fit in ``timeout`` at the controller's rate are missing (a
stuck clock), or when the controller was not called for ``timeout`` seconds. Until the
first valid sample, and in safe mode, the command is ``tau = g(q) - d dq``, a damped
stop against gravity, at the last finite follower state if the current one is not
finite. A singular follower or virtual-manipulator configuration enters the same safe
mode (:func:`singular_reason`, before any law divides). The state is a record
(:func:`watchdog_dtype`);
:class:`armsync.live.controller.SyncController` and the compiled realistic loop call the
same functions.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba.extending import register_jitable

from armsync.linalg import scale, sub
from armsync.models.base import Array
from armsync.records import new_records

#: Why safe mode was entered (``W["reason"]``): no sample for the timeout, too many
#: consecutive missing samples, no call for the timeout, a singular follower or
#: virtual-manipulator configuration (:func:`singular_reason`).
REASONS = {1: "no valid leader sample for more than {timeout:g} s",
           2: "more than {calls} consecutive leader samples missing (a stuck clock?)",
           3: "the controller was not called for more than {timeout:g} s",
           4: "singular follower configuration (singularity measure below {threshold:g})",
           5: "singular virtual manipulator configuration (singularity measure below "
              "{threshold:g})"}
#: The codes of :data:`REASONS` for a singular configuration.
SINGULAR_FOLLOWER, SINGULAR_VIRTUAL = 4, 5


def watchdog_dtype(n: int, n_f: int | None = None) -> np.dtype:
    """Fields of the watchdog: held samples and times, safe-mode entry, counters, limit.

    ``n``: the leader's joints (the held sample), ``n_f``: the follower's (default ``n``).
    """
    n_f = n if n_f is None else n_f
    return np.dtype([("last_qm", "f8", (n,)), ("has_last", "b1"), ("last_valid_t", "f8"),
                     ("safe_since", "f8"), ("missed", "i8"), ("steps", "i8"),
                     ("first_t", "f8"), ("last_t", "f8"), ("run_missed", "i8"),
                     ("max_missed", "i8"), ("reason", "i8"), ("last_q", "f8", (n_f,)),
                     ("has_q", "b1")])


def new_watchdog(n: int, max_missed: int = 2**62, n_f: int | None = None) -> np.ndarray:
    """A fresh watchdog record: nothing held, not in safe mode.

    ``max_missed``: consecutive missing samples allowed (``timeout x rate``); ``n``, ``n_f``
    as in :func:`watchdog_dtype`.
    """
    W = new_records(watchdog_dtype(n, n_f))
    W["last_valid_t"] = W["safe_since"] = W["first_t"] = W["last_t"] = math.nan
    W["max_missed"] = max_missed
    return W


@register_jitable
def watchdog(W: Any, t: float, q_m: Array, present: bool, q: Array, timeout: float
             ) -> tuple[bool, bool]:
    """Take the leader sample ``q_m`` (``present`` false: nothing arrived) at ``t``.

    ``q`` is the follower's measured position (its last finite value is kept for the
    safe stop). Returns ``(run_law, entered)``: whether the laws run on the held sample
    ``W["last_qm"]``, and whether safe mode was entered at this call.
    """
    W["steps"] += 1
    gap = 0.0 if np.isnan(W["last_t"]) else t - W["last_t"]
    if np.isnan(W["first_t"]):
        W["first_t"] = t
    W["last_t"] = t
    if all_finite(q):
        W["last_q"][:] = q
        W["has_q"] = True
    valid = present and all_finite(q_m)
    if valid:
        W["last_qm"][:] = q_m
        W["has_last"], W["last_valid_t"] = True, t
        W["run_missed"] = 0
    else:
        W["missed"] += 1
        W["run_missed"] += 1
    since = W["last_valid_t"] if W["has_last"] else W["first_t"]
    reason = (1 if t - since > timeout else 2 if W["run_missed"] > W["max_missed"]
              else 3 if gap > timeout else 0)
    entered = enter_safe_mode(W, t, reason) if reason != 0 else False
    return bool(np.isnan(W["safe_since"]) and W["has_last"]), entered


@register_jitable
def enter_safe_mode(W: Any, t: float, reason: int) -> bool:
    """Latch safe mode at ``t`` for ``reason`` (:data:`REASONS`) unless already in it.

    Returns whether it was entered at this call.
    """
    if not np.isnan(W["safe_since"]):
        return False
    W["safe_since"], W["reason"] = t, reason
    return True


@register_jitable
def singular_reason(measure_q: float, measure_v: float, threshold: float) -> int:
    """:data:`SINGULAR_FOLLOWER` or :data:`SINGULAR_VIRTUAL`: a measure below ``threshold``.

    ``measure_q``, ``measure_v``: the singularity measures (the arm's
    ``singularity_measure``) of the measured follower ``q`` and of the virtual
    manipulator's ``q_v``; 0 when neither is below (a NaN measure is not: a non-finite
    measurement is the other rules' case).
    """
    if measure_q < threshold:
        return SINGULAR_FOLLOWER
    if measure_v < threshold:
        return SINGULAR_VIRTUAL
    return 0


@register_jitable
def safe_state(W: Any, q: Array, dq: Array) -> tuple[Array, Array, bool]:
    """``(q, dq, ok)`` for the safe stop: the measured state, or the last finite ``q``.

    A non-finite ``q`` is replaced by the last finite one, at rest (``dq = 0``); a
    non-finite ``dq`` by rest. ``ok`` is false when no finite ``q`` was ever measured.
    """
    n = len(q)
    q_s, dq_s = np.empty(n), np.zeros(n)
    finite_q = all_finite(q)
    for i in range(n):
        q_s[i] = q[i] if finite_q else W["last_q"][i]
    if finite_q and all_finite(dq):
        for i in range(n):
            dq_s[i] = dq[i]
    return q_s, dq_s, finite_q or W["has_q"]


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
