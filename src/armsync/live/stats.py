"""What a live loop recorded, summed up: period jitter, step time, leader link, sync error.

:func:`summarize` turns the per-tick records of :func:`armsync.live.udp.run_receiver`
into a :class:`LiveRun`; :func:`format_table` prints it.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from armsync.config.scenario import Scenario
from armsync.models.base import Array, coordinate_groups

#: The per-tick records, by name: shape ``(ticks,)`` or ``(ticks, joints)``.
RECORDS = {
    "t": "controller time of the tick, since the first tick [s]",
    "period_s": "wall time since the previous tick [s] (NaN at the first)",
    "step_s": "wall time of SyncController.command [s]",
    "busy_s": "wall time of the whole tick: plant step, socket drain, command, records [s]",
    "age_s": "receiver's clock minus the stamp of the leader sample held [s]",
    "seq": "sequence number of the new sample given at the tick (-1: none, q_m = None)",
    "q_m": "that sample's leader joint positions [rad] (NaN: none)",
    "q": "follower joint positions read [rad]",
    "dq": "follower joint velocities read [rad/s]",
    "tau": "joint torques commanded [N m]",
    "read": "datagrams read from the socket at the tick (at most the guard's max_per_tick)",
}


@dataclass(frozen=True)
class LiveRun:
    """The records of one live loop (:data:`RECORDS`), its statistics and its events.

    ``stats`` (floats; NaN where undefined): ``rate_hz``, ``ticks``, ``late_ticks``
    (ticks that began after the next tick's deadline); ``period_{mean,std,p99,max}_ms``;
    ``step_{mean,p99,max}_us`` and ``busy_p99_us``; the link's ``received``,
    ``superseded``, ``out_of_order``, ``dropped`` (the two together), ``bad``, ``lost``
    (sequence numbers never seen), ``received_fraction`` (of the sequence numbers
    sent); the peer rule's drops (:mod:`armsync.live.guard`): ``foreign``, ``bad_key``,
    ``out_of_window``, ``implausible`` (also in ``dropped``), ``capped_ticks`` and
    ``overflow``; ``read_max`` (datagrams read at one tick, at most); ``new_samples`` (ticks
    with one), ``stale_ticks`` (ticks without one, from the
    first to the last new sample); ``age_{mean,p99,max}_ms`` over the same ticks;
    ``last_sample_s``; ``leader_samples_missed`` (the controller's count); ``safe_mode_s``
    (when the watchdog entered safe mode) and ``safe_mode_after_last_ms``; and
    ``sync_error_m``, ``|x - x_m|`` over the position coordinates (``x_m`` mapped into
    the follower's space by ``[mapping]``, as the metrics' sync error) at the tick of the
    last new sample.
    """

    records: dict[str, Array]
    stats: dict[str, float]
    events: list[dict[str, object]]
    backend: str
    address: Any
    #: the address datagrams were taken from (``None``: none came)
    peer: Any = None


def _q(values: Array, p: float) -> float:
    """The ``p``-th percentile of the finite ``values`` (NaN if none)."""
    v = values[np.isfinite(values)]
    return float(np.percentile(v, p)) if v.size else math.nan


def _mean(values: Array) -> float:
    v = values[np.isfinite(values)]
    return float(v.mean()) if v.size else math.nan


def summarize(scenario: Scenario, ctrl: Any, inbox: Any, records: dict[str, Array], *,
              rate_hz: float, late: int, backend: str, address: Any) -> LiveRun:
    """The :class:`LiveRun` of a finished loop.

    ``ctrl`` is the loop's :class:`~armsync.live.controller.SyncController` (read through its
    public ``leader_samples_missed``, ``safe_mode_since`` and ``events``), ``inbox`` its
    :class:`~armsync.live.udp.Inbox` (the link's counters).
    """
    r = records
    new = np.flatnonzero(r["seq"] >= 0)
    first, last = (int(new[0]), int(new[-1])) if new.size else (0, -1)
    window = slice(first, last + 1)
    period, step, age = r["period_s"], r["step_s"], r["age_s"][window]
    safe = ctrl.safe_mode_since
    t_last = float(r["t"][last]) if new.size else math.nan
    sync = math.nan
    if new.size:  # as the metrics' sync error: the position rows, x_m mapped
        pos = coordinate_groups(scenario.leader)[0][1]
        x = scenario.follower.fk(r["q"][last])
        x_m = scenario.workspace_map.apply(scenario.leader.fk(r["q_m"][last]))
        sync = float(np.linalg.norm((x - x_m)[pos]))
    span = max(inbox.span, 1)
    stats: dict[str, float] = {
        "rate_hz": float(rate_hz), "ticks": float(len(r["t"])), "late_ticks": float(late),
        "period_mean_ms": 1e3 * _mean(period),
        "period_std_ms": 1e3 * float(np.nanstd(period)) if len(period) > 1 else math.nan,
        "period_p99_ms": 1e3 * _q(period, 99), "period_max_ms": 1e3 * _q(period, 100),
        "step_mean_us": 1e6 * _mean(step), "step_p99_us": 1e6 * _q(step, 99),
        "step_max_us": 1e6 * _q(step, 100), "busy_p99_us": 1e6 * _q(r["busy_s"], 99),
        "received": float(inbox.received), "superseded": float(inbox.superseded),
        "out_of_order": float(inbox.out_of_order),
        "dropped": float(inbox.superseded + inbox.out_of_order + inbox.implausible),
        "bad": float(inbox.bad),
        "foreign": float(inbox.foreign), "bad_key": float(inbox.bad_key),
        "out_of_window": float(inbox.out_of_window), "implausible": float(inbox.implausible),
        "capped_ticks": float(inbox.capped_ticks), "overflow": float(inbox.overflow),
        "read_max": float(r["read"].max()) if len(r["read"]) else 0.0,
        "lost": float(max(0, inbox.span - inbox.received)),
        "received_fraction": min(1.0, inbox.received / span),
        "new_samples": float(new.size), "stale_ticks": float(last + 1 - first - new.size),
        "age_mean_ms": 1e3 * _mean(age), "age_p99_ms": 1e3 * _q(age, 99),
        "age_max_ms": 1e3 * _q(age, 100), "last_sample_s": t_last,
        "leader_samples_missed": float(ctrl.leader_samples_missed),
        "safe_mode_s": math.nan if safe is None else float(safe),
        "safe_mode_after_last_ms": math.nan if safe is None else 1e3 * (safe - t_last),
        "sync_error_m": sync,
    }
    return LiveRun(records, stats, list(ctrl.events), backend, address, inbox.peer)


def _peer(peer: Any) -> str:
    """``host:port`` (``host:*``: any port) of the receiver's peer, ``none`` if none."""
    if peer is None:
        return "none"
    return f"{peer[0]}:{'*' if peer[1] is None else peer[1]}"


def format_table(run: LiveRun) -> str:
    """The statistics of ``run`` as a short table (the one docs/embedding.md shows)."""
    s = run.stats
    when = (f"{s['safe_mode_after_last_ms']:.1f} ms after the last sample"
            if s["safe_mode_after_last_ms"] >= 0 else "before the last sample (latched)")
    safe = ("not entered" if math.isnan(s["safe_mode_s"]) else
            f"safe mode at t = {s['safe_mode_s']:.3f} s, {when}: "
            f"{run.events[0]['reason'] if run.events else '?'}")
    rows = [
        f"loop      {s['ticks']:.0f} ticks at {s['rate_hz']:g} Hz, backend {run.backend}, "
        f"leader on udp {run.address[0]}:{run.address[1]}, {s['late_ticks']:.0f} late",
        f"period    mean {s['period_mean_ms']:.4f} ms  std {s['period_std_ms']:.4f} ms  "
        f"p99 {s['period_p99_ms']:.3f} ms  max {s['period_max_ms']:.3f} ms",
        f"step      mean {s['step_mean_us']:.1f} us  p99 {s['step_p99_us']:.1f} us  "
        f"max {s['step_max_us']:.1f} us  (whole tick p99 {s['busy_p99_us']:.1f} us)",
        f"samples   received {s['received']:.0f} ({100 * s['received_fraction']:.1f} %)  "
        f"dropped {s['dropped']:.0f}  bad {s['bad']:.0f}  lost {s['lost']:.0f}  "
        f"stale ticks {s['stale_ticks']:.0f}",
        f"guard     peer {_peer(run.peer)}  foreign {s['foreign']:.0f}  bad key "
        f"{s['bad_key']:.0f}  window {s['out_of_window']:.0f}  implausible "
        f"{s['implausible']:.0f}  capped {s['capped_ticks']:.0f}  overflow "
        f"{s['overflow']:.0f}",
        f"age       mean {s['age_mean_ms']:.3f} ms  p99 {s['age_p99_ms']:.3f} ms  "
        f"max {s['age_max_ms']:.3f} ms",
        f"watchdog  {safe}",
        f"sync      |x - x_m| = {s['sync_error_m']:.4f} m at the last sample "
        f"(t = {s['last_sample_s']:.3f} s)",
    ]
    return "\n".join(rows)
