r"""Joint encoders as pure functions: quantization, noise, drops, transport delay, velocity.

The state of one arm's encoders is a record (:func:`sensor_dtype`: the newest sample
that has arrived, the last raw position for the velocity difference and its filter, the
ring's head and count) beside an array, the ring buffer of samples in flight (the
transport delay, :func:`sensor_buffer`). The buffer's length depends on the delay; it is
an array, not a field of the record, so that the record's type (and the compiled loop)
is the same for every delay. :func:`sensor_sample` takes
a sample of the true ``(q, dq)``, :func:`sensor_read` delivers what has arrived by a
time. The random draws come from a ``numpy.random.Generator`` passed in (numba draws
the same stream), in the order: noise, then the drop decision.

Velocity ``"difference"``: the backward difference of successive kept measured positions
over their time difference, through a first-order low-pass of cut-off ``f_c``:
``dq_f <- dq_f + (1 - exp(-2 pi f_c h)) (dq_raw - dq_f)`` (``f_c = 0``: unfiltered).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba.extending import register_jitable

from armsync.models.base import Array

#: Slack on the arrival test ``t_sample + delay <= t`` [s] (round-off of the time grid).
ARRIVAL_SLACK_S = 1e-12
IDEAL, DIFFERENCE = 0, 1


def sensor_settings_dtype() -> np.dtype:
    """Fields of the encoder settings (the same for both arms)."""
    return np.dtype([("step", "f8"), ("noise_std", "f8"), ("drop_p", "f8"), ("delay", "f8"),
                     ("velocity", "i8"), ("filter_hz", "f8")])


def sensor_dtype(n: int) -> np.dtype:
    """Fields of one arm's encoder state (the samples in flight are in :func:`sensor_buffer`)."""
    return np.dtype([("head", "i8"), ("count", "i8"),
                     ("has_latest", "b1"), ("latest_t", "f8"), ("latest_q", "f8", (n,)),
                     ("latest_dq", "f8", (n,)), ("has_raw", "b1"), ("raw_t", "f8"),
                     ("raw_q", "f8", (n,)), ("dq_filt", "f8", (n,)), ("samples", "i8"),
                     ("dropped", "i8")])


def sensor_buffer(n: int, capacity: int) -> Array:
    """The ring buffer of ``capacity`` samples in flight: rows ``[t, q (n), dq (n)]``."""
    return np.zeros((capacity, 1 + 2 * n))


@register_jitable
def quantize(q: Array, step: float) -> Array:
    """Encoder reading: the nearest multiple of ``step`` (``step = 0``: exact)."""
    out = np.empty(len(q))
    for i in range(len(q)):
        out[i] = np.round(q[i] / step) * step if step > 0.0 else q[i]
    return out


@register_jitable
def sensor_sample(E: Any, B: Array, SS: Any, rng: Any, t: float, q: Array, dq: Array
                  ) -> None:
    """Sample the true ``(q, dq)`` at ``t`` into the encoder ``E`` and its buffer ``B``.

    The sample arrives later (:func:`sensor_read`).
    """
    n = len(q)
    E["samples"] += 1
    q_meas = quantize(q, SS["step"])
    if SS["noise_std"] > 0.0:
        for i in range(n):
            q_meas[i] += rng.normal(0.0, SS["noise_std"])
    if SS["drop_p"] > 0.0 and rng.random() < SS["drop_p"]:
        E["dropped"] += 1
        return
    dq_meas = np.empty(n)
    if SS["velocity"] == IDEAL:
        for i in range(n):
            dq_meas[i] = dq[i]
    elif not E["has_raw"]:  # first kept sample: no difference yet, start at rest
        E["has_raw"], E["raw_t"] = True, t
        E["raw_q"][:] = q_meas
        dq_meas[:] = E["dq_filt"]
    else:
        h = t - E["raw_t"]
        fc = SS["filter_hz"]
        alpha = 1.0 - math.exp(-2.0 * math.pi * fc * h) if fc > 0.0 else 1.0
        for i in range(n):
            dq_raw = (q_meas[i] - E["raw_q"][i]) / h  # backward difference
            E["dq_filt"][i] = E["dq_filt"][i] + alpha * (dq_raw - E["dq_filt"][i])  # low-pass
        E["raw_t"] = t
        E["raw_q"][:] = q_meas
        dq_meas[:] = E["dq_filt"]
    cap = B.shape[0]
    if E["count"] == cap:  # full: the oldest sample in flight is lost
        E["head"], E["count"] = (E["head"] + 1) % cap, E["count"] - 1
    j = (E["head"] + E["count"]) % cap
    B[j, 0] = t
    B[j, 1:1 + n] = q_meas
    B[j, 1 + n:] = dq_meas
    E["count"] += 1


@register_jitable
def sensor_read(E: Any, B: Array, SS: Any, t: float) -> bool:
    """Deliver every sample that has arrived by ``t``; whether one has ever arrived.

    The newest arrived sample is then ``E["latest_q"]``, ``E["latest_dq"]`` (taken at
    ``E["latest_t"]``).
    """
    cap, n = B.shape[0], len(E["latest_q"])
    while E["count"] > 0 and B[E["head"], 0] + SS["delay"] <= t + ARRIVAL_SLACK_S:
        j = E["head"]
        E["has_latest"], E["latest_t"] = True, B[j, 0]
        E["latest_q"][:] = B[j, 1:1 + n]
        E["latest_dq"][:] = B[j, 1 + n:]
        E["head"], E["count"] = (j + 1) % cap, E["count"] - 1
    return bool(E["has_latest"])
