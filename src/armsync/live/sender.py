"""The leader's side of the UDP link: its joint positions, one datagram per sample, on time.

:func:`stream_leader` replays joint positions (a scenario's simulated run, a scenario's
recorded leader held at the rate or at its own stamps, or any array) on deadlines, one
datagram of :mod:`armsync.live.wire` per sample (:func:`~armsync.live.wire.encode`:
``seq``, ``stamp``, the leader's ``n_m`` positions ``q_m``, little endian, and the HMAC
trailer with a shared key). :mod:`armsync.live.udp` is the receiver, and the command line.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import dataclasses
import math
import socket
import time
from typing import Any

import numpy as np

from armsync.config.scenario import Scenario
from armsync.engines.simulator import simulate
from armsync.live.wire import encode
from armsync.models.base import Array
from armsync.recording.hold import hold_on_grid

#: The last part of every wait that is spun instead of slept [s]: ``time.sleep`` wakes up
#: 50-100 us late on Linux (timer slack and scheduling); spinning the rest absorbs that.
SPIN_S = 200e-6


def sleep_until(deadline: float, spin_s: float = SPIN_S) -> float:
    """Wait until ``time.perf_counter()`` reaches ``deadline``; returns the wake-up time.

    Sleeps until ``spin_s`` before the deadline, then spins.
    """
    while True:
        now = time.perf_counter()
        left = deadline - now
        if left <= 0.0:
            return now
        if left > spin_s:
            time.sleep(left - spin_s)


def check_port(port: int, *, any_free: bool = False) -> int:
    """``port`` if it is in 1..65535 (0 too with ``any_free``: the receiver's any free port).

    Raises ``ValueError`` naming it otherwise (the socket module would take 70000 as
    4464, 70000 modulo 65536).
    """
    low = 0 if any_free else 1
    if isinstance(port, bool) or not isinstance(port, int) or not low <= port <= 65535:
        raise ValueError(f"port: must be a whole number in {low}..65535, got {port!r}")
    return port


def udp_address(host: str, port: int) -> tuple[int, Any]:
    """The address family and socket address of ``host:port`` for UDP."""
    family, _, _, _, addr = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
    return family, addr


def leader_samples(scenario: Scenario, rate_hz: float, duration_s: float) -> Array:
    """The leader's joint positions of ``scenario`` every ``1/rate_hz``, shape ``(K, n_m)``.

    ``K = round(duration_s * rate_hz)``. A recorded leader (``[leader] source =
    "recorded"``) is its recording as a receiver at ``rate_hz`` sees it: row ``k`` is the
    latest sample whose stamp has passed at ``k / rate_hz``
    (:func:`armsync.recording.hold.hold_on_grid`, the simulator's rule; a NaN row, a
    missing sample, passes). A simulated leader is :func:`armsync.engines.simulator.simulate` of
    ``scenario`` with ``t_end = duration_s``, its nearest samples to ``k / rate_hz``.
    """
    times = np.arange(round(duration_s * rate_hz)) / rate_hz
    if scenario.recording is not None:

        data = scenario.recording.data
        return np.ascontiguousarray(hold_on_grid(data.t, data.q, times)[0])

    sim = dataclasses.replace(scenario.simulation, t_end=duration_s)
    result = simulate(dataclasses.replace(scenario, simulation=sim))
    q_m = result["q_m"]
    rows = np.clip(np.rint(times * scenario.simulation.sample_rate_hz), 0, len(q_m) - 1)
    return np.ascontiguousarray(q_m[rows.astype(int)])


def leader_stream(leader: Scenario | Array, rate_hz: float | None,
                  duration_s: float | None) -> tuple[Array, Array]:
    """``(times, samples)``: when each datagram leaves (since the first) [s], and its row.

    ``rate_hz = None`` sends a recorded leader's samples at their own stamps (e.g. 30 fps
    for a LeRobot episode), those before ``duration_s`` (default: all). Otherwise rows
    of :func:`leader_samples` (a scenario, over ``duration_s``, by default its ``t_end``)
    or of the array ``leader`` (until they or ``duration_s`` run out), every
    ``1 / rate_hz``.
    """
    if rate_hz is None:
        recording = leader.recording if isinstance(leader, Scenario) else None
        if recording is None:
            raise ValueError("rate_hz = None (the recording's own stamps) needs a scenario "
                             "with a recorded leader")
        t, q = np.asarray(recording.data.t, dtype=float), recording.data.q
        keep = t < (math.inf if duration_s is None else duration_s)
        return t[keep] - t[0], np.ascontiguousarray(q[keep], dtype=float)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz: must be a finite number > 0, got {rate_hz!r}")
    if isinstance(leader, Scenario):
        samples = leader_samples(leader, rate_hz, duration_s or leader.simulation.t_end)
    else:
        samples = np.asarray(leader, dtype=float)
    if samples.ndim != 2 or samples.shape[1] == 0:
        raise ValueError(f"leader: expected joint positions of shape (N, n), got "
                         f"{samples.shape}")
    if isinstance(leader, Scenario) and samples.shape[1] != leader.leader.n:
        raise ValueError(f"leader: {samples.shape[1]} joint positions per sample for a "
                         f"leader of {leader.leader.n} joints")
    count = len(samples) if duration_s is None else min(len(samples),
                                                        round(duration_s * rate_hz))
    return np.arange(count) / rate_hz, samples[:count]


def stream_leader(address: tuple[str, int], leader: Scenario | Array,
                  rate_hz: float | None = 1000.0, duration_s: float | None = None, *,
                  spin_s: float = SPIN_S, key: bytes | None = None) -> int:
    """Send leader joint positions to ``address`` at ``rate_hz``; returns the count sent.

    ``leader``: a scenario (its simulated run, or its recording held at ``rate_hz``,
    :func:`leader_samples`, over ``duration_s``, by default its ``t_end``; ``rate_hz =
    None``: a recording at its own stamps) or joint positions of shape ``(N, n)``, one
    row per datagram (:func:`leader_stream`). Datagram ``k`` carries ``seq = k`` and
    row ``k`` (``n_m`` values for a scenario); it leaves at ``t0 + times[k]`` (deadlines,
    not sleeps of one period, so the rate does not drift). Send errors (no receiver
    yet) are ignored. With ``key`` each datagram carries its HMAC trailer
    (:func:`armsync.live.wire.encode`). A port outside 1..65535 raises ``ValueError``.
    """
    check_port(address[1])
    times, samples = leader_stream(leader, rate_hz, duration_s)
    count = len(samples)
    family, addr = udp_address(*address)
    with socket.socket(family, socket.SOCK_DGRAM) as sock:
        t0 = time.perf_counter()
        for k in range(count):
            sleep_until(t0 + times[k], spin_s)
            try:
                sock.sendto(encode(k, time.monotonic(), samples[k], key), addr)
            except OSError:  # e.g. the receiver's port not open yet (ICMP refused)
                pass
    return count
