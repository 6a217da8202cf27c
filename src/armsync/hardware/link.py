"""The leader -> follower link as one pure law, and the records it runs on.

:func:`link_step` is the law (``[link]``, :class:`armsync.config.link.LinkSettings`):
at the controller tick ``t`` the leader side may send its latest measured sample (a
packet stamped with the sample's time), which is lost or enqueued with its latency;
then every packet whose arrival time has passed leaves the queue, and the follower side
keeps the newest sample by stamp, so it never goes back in time. Its random numbers
are drawn before the run (:func:`link_arrays`), the same for the compiled and the numpy
loops. The link's state lives in the realistic loop's link record (:func:`link_dtype`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba.extending import register_jitable

from armsync.models.base import Array

#: A packet has arrived at ``t`` when its arrival time is at most ``t + LINK_EPS`` [s]
#: (a latency that is a whole number of controller periods is not lost to rounding).
LINK_EPS = 1e-9
#: Columns of the packet queue before the sample: send time, arrival time, stamp, busy.
SEND_T, ARRIVE_T, STAMP, BUSY, SAMPLE = 0, 1, 2, 3, 4


def link_dtype(n: int, m: int | None = None) -> np.dtype:
    """Fields of the link record: the safety layer's and the network link's state.

    ``last_leader_t``, ``x_link``, ``dls_steps``: the last leader sample time, the last
    valid x_m and the steps with damped least squares. The network link: ``on``,
    ``every`` (controller ticks per packet), ``delay``, ``jitter``, ``loss_p``; the
    receiver's ``got``, ``held_t``, ``held_q``; the recorded sender's ``src_t``; the
    counters ``sent``, ``lost``, ``delivered``, ``stale`` (arrived older than the held
    one), ``overrun``; the sums and maxima of the latency and of the received age.
    """
    m = n if m is None else m  # n: the leader's joints, m: the coordinates
    return np.dtype([("last_leader_t", "f8"), ("x_link", "f8", (m,)), ("dls_steps", "i8"),
                     ("on", "b1"), ("every", "i8"), ("delay", "f8"), ("jitter", "f8"),
                     ("loss_p", "f8"), ("got", "b1"), ("held_t", "f8"), ("held_q", "f8", (n,)),
                     ("src_t", "f8"), ("sent", "i8"), ("lost", "i8"), ("delivered", "i8"),
                     ("stale", "i8"), ("overrun", "i8"), ("lat_sum", "f8"), ("lat_max", "f8"),
                     ("age_sum", "f8"), ("age_max", "f8"), ("ticks", "i8")])


def link_arrays(link: Any, sensor_seed: int, controller_rate: float, grid: Array,
                q_m0: Array) -> tuple[dict[str, Any], Array, Array]:
    """The link's settings for the record, its queue and its draws for the run on ``grid``.

    Returns ``(fields, queue, draws)``: the record's fields to set; the packet queue
    ``(C, 4 + n)`` (columns :data:`SEND_T` ... :data:`SAMPLE`), large enough for every
    packet in flight; ``draws`` ``(K, 3)``: per tick a uniform number for the loss and
    one for the jitter, and a column the loop fills with the received sample's age
    (NaN without a link).
    """
    n, K = len(q_m0), grid.size
    draws = np.full((K, 3), np.nan)
    fields: dict[str, Any] = {"on": not link.ideal, "every": 1, "got": False,
                              "held_t": float(grid[0]) if K else 0.0, "held_q": q_m0,
                              "src_t": math.nan}
    if link.ideal:
        return fields, np.zeros((1, SAMPLE + n)), draws
    rate = link.rate_hz or controller_rate
    fields.update(every=int(round(controller_rate / rate)), delay=link.delay_s,
                  jitter=link.jitter_s, loss_p=link.loss_probability)
    capacity = int(math.ceil((link.delay_s + link.jitter_s) * rate)) + 4
    draws[:, :2] = np.random.default_rng(link.seed_for(sensor_seed)).random((K, 2))
    return fields, np.zeros((capacity, SAMPLE + n)), draws


@register_jitable
def link_step(L: Any, B: Array, t: float, stamp: float, sample: Array, send: bool,
              u_loss: float, u_jit: float) -> tuple[Array, bool, float]:
    """One tick of the link: ``(held sample, fresh, age)``; ``L``, ``B`` updated (pure law).

    ``L`` is the link record (:func:`link_dtype`), ``B`` the packet queue. With ``send``
    and a finite ``stamp`` a packet carrying ``sample`` leaves at ``t``: lost when
    ``u_loss < loss_p``, else it arrives at ``t + delay + jitter * u_jit``. The receiver
    takes each arrived packet whose stamp is newer than the held one (``fresh``: a new
    sample this tick). Until the first packet arrives it holds the leader's initial
    reading, counted as fresh (as the encoders before their first sample). ``age`` is
    ``t`` minus the held sample's stamp.
    """
    if send and not math.isnan(stamp):
        L["sent"] += 1
        if u_loss < L["loss_p"]:
            L["lost"] += 1
        else:
            slot = -1
            for i in range(B.shape[0]):
                if B[i, BUSY] == 0.0:
                    slot = i
                    break
            if slot < 0:  # no room: cannot happen with link_arrays' capacity
                L["overrun"] += 1
                L["lost"] += 1
            else:
                B[slot, SEND_T] = t
                B[slot, ARRIVE_T] = t + L["delay"] + L["jitter"] * u_jit
                B[slot, STAMP] = stamp
                B[slot, BUSY] = 1.0
                for j in range(len(sample)):
                    B[slot, SAMPLE + j] = sample[j]
    fresh = False
    for i in range(B.shape[0]):
        if B[i, BUSY] != 0.0 and B[i, ARRIVE_T] <= t + LINK_EPS:
            B[i, BUSY] = 0.0
            latency = t - B[i, SEND_T]
            L["delivered"] += 1
            L["lat_sum"] += latency
            L["lat_max"] = max(L["lat_max"], latency)
            if not L["got"] or B[i, STAMP] > L["held_t"]:
                L["got"] = True
                L["held_t"] = B[i, STAMP]
                for j in range(len(sample)):
                    L["held_q"][j] = B[i, SAMPLE + j]
                fresh = True
            else:
                L["stale"] += 1
    if not L["got"]:
        fresh = True
    age = t - L["held_t"]
    L["ticks"] += 1
    L["age_sum"] += age
    L["age_max"] = max(L["age_max"], age)
    return L["held_q"].copy(), fresh, age


def link_report(L: Any) -> dict[str, Any]:
    """What the link did (the ``link`` entry of the result's hardware data), or ``{}``.

    ``latency_mean_s``, ``latency_max_s``: from sending to the tick that received, over
    the delivered packets; ``loss_fraction``: lost / sent; ``age_mean_s``,
    ``age_max_s``: the held sample's age over the ticks; ``stale``: packets that
    arrived older than the sample held (out of order), not used.
    """
    if not L["on"]:
        return {}
    sent, got, ticks = int(L["sent"]), int(L["delivered"]), max(int(L["ticks"]), 1)
    return {"link": {
        "packets_sent": sent, "packets_lost": int(L["lost"]), "packets_stale": int(L["stale"]),
        "loss_fraction": int(L["lost"]) / max(sent, 1),
        "latency_mean_s": float(L["lat_sum"]) / got if got else math.nan,
        "latency_max_s": float(L["lat_max"]) if got else math.nan,
        "age_mean_s": float(L["age_sum"]) / ticks, "age_max_s": float(L["age_max"])}}
