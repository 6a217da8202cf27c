"""The leader's joint positions over UDP, and a fixed-rate loop of the controller fed by them.

:func:`stream_leader` is the leader's side: it replays joint positions (a scenario's
simulated run, a scenario's recorded leader held at the rate or at its own stamps, or any
array) on deadlines, one datagram of :mod:`armsync.live.wire` per sample (:func:`encode`:
``seq``, ``stamp``, the leader's ``n_m`` positions ``q_m``, little endian).
:func:`run_receiver` is the follower's side: every tick of a fixed-rate loop it drains a
non-blocking socket, keeps the newest sample, calls
:meth:`armsync.controller.SyncController.command` (with ``None`` when no new sample came,
so that the controller's watchdog sees the silence), and advances the scenario's follower
(``n`` joints, :func:`armsync.plants.make_plant` with its ``[plant]``, MuJoCo or the ODE,
as the sampled simulator does) by the measured period.
``python -m armsync.live.udp --help`` runs either side, or both (``--demo``).

``stamp`` and the receiver's clock are both ``time.monotonic()``: on one host (or with
synchronized clocks) the receiver's clock minus ``stamp`` is the age of a sample.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import math
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from armsync.backend import Backend
from armsync.config import Scenario
from armsync.live.stats import LiveRun, format_table, summarize
from armsync.live.wire import Inbox, Sample, decode, encode, newer
from armsync.models.base import Array

#: The last part of every wait that is spun instead of slept [s]: ``time.sleep`` wakes up
#: 50-100 us late on Linux (timer slack and scheduling); spinning the rest absorbs that.
SPIN_S = 200e-6

__all__ = ["Inbox", "LiveRun", "advance", "bind_receiver", "decode", "demo", "encode",
           "format_table", "leader_samples", "leader_stream", "newer", "run_receiver",
           "sleep_until", "stream_leader"]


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


def _address(host: str, port: int) -> tuple[int, Any]:
    """The address family and socket address of ``host:port`` for UDP."""
    family, _, _, _, addr = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
    return family, addr


def leader_samples(scenario: Scenario, rate_hz: float, duration_s: float) -> Array:
    """The leader's joint positions of ``scenario`` every ``1/rate_hz``, shape ``(K, n_m)``.

    ``K = round(duration_s * rate_hz)``. A recorded leader (``[leader] source =
    "recorded"``) is its recording as a receiver at ``rate_hz`` sees it: row ``k`` is the
    latest sample whose stamp has passed at ``k / rate_hz``
    (:func:`armsync.recording.hold.hold_on_grid`, the simulator's rule; a NaN row, a
    missing sample, passes). A simulated leader is :func:`armsync.simulator.simulate` of
    ``scenario`` with ``t_end = duration_s``, its nearest samples to ``k / rate_hz``.
    """
    times = np.arange(round(duration_s * rate_hz)) / rate_hz
    if scenario.recording is not None:
        from armsync.recording.hold import hold_on_grid

        data = scenario.recording.data
        return np.ascontiguousarray(hold_on_grid(data.t, data.q, times)[0])
    from armsync.simulator import simulate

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
                  spin_s: float = SPIN_S) -> int:
    """Send leader joint positions to ``address`` at ``rate_hz``; returns the count sent.

    ``leader``: a scenario (its simulated run, or its recording held at ``rate_hz``,
    :func:`leader_samples`, over ``duration_s``, by default its ``t_end``; ``rate_hz =
    None``: a recording at its own stamps) or joint positions of shape ``(N, n)``, one
    row per datagram (:func:`leader_stream`). Datagram ``k`` carries ``seq = k`` and
    row ``k`` (``n_m`` values for a scenario); it leaves at ``t0 + times[k]`` (deadlines,
    not sleeps of one period, so the rate does not drift). Send errors (no receiver
    yet) are ignored.
    """
    times, samples = leader_stream(leader, rate_hz, duration_s)
    count = len(samples)
    family, addr = _address(*address)
    with socket.socket(family, socket.SOCK_DGRAM) as sock:
        t0 = time.perf_counter()
        for k in range(count):
            sleep_until(t0 + times[k], spin_s)
            try:
                sock.sendto(encode(k, time.monotonic(), samples[k]), addr)
            except OSError:  # e.g. the receiver's port not open yet (ICMP refused)
                pass
    return count


def advance(plant: Any, tau: Array, lag: float, period: float, quantum: float) -> float:
    """Step ``plant`` with ``tau`` held over about ``lag`` seconds; returns the time stepped.

    In pieces of about ``period`` (after a stall: several, so that the integration step
    stays about the simulator's). ``quantum > 0`` is a fixed-step plant's timestep (MuJoCo
    steps ``round(h / timestep)`` times per call): only whole steps are taken, the rest of
    ``lag`` is left for the next call, so that the plant's time keeps to the wall clock
    (a call of 0.2 ms would otherwise be one 0.5 ms step, and the plant run ahead).
    """
    if quantum <= 0.0:
        pieces = max(1, round(lag / period))
        for _ in range(pieces):
            plant.step(tau, lag / pieces)
        return lag
    steps, chunk = math.floor(lag / quantum + 1e-6), max(1, round(period / quantum))
    for first in range(0, steps, chunk):
        plant.step(tau, min(chunk, steps - first) * quantum)
    return steps * quantum


def bind_receiver(host: str = "127.0.0.1", port: int = 0) -> socket.socket:
    """A non-blocking UDP socket bound to ``host:port`` (``port = 0``: any free port)."""
    family, addr = _address(host, port)
    sock = socket.socket(family, socket.SOCK_DGRAM)
    sock.bind(addr)
    sock.setblocking(False)
    return sock


def run_receiver(source: socket.socket | tuple[str, int], scenario: Scenario, *,
                 duration_s: float, rate_hz: float | None = None, backend: Backend = "auto",
                 wait_s: float = 10.0, spin_s: float = SPIN_S,
                 on_ready: Callable[[], object] | None = None) -> LiveRun:
    """Run the controller at ``rate_hz`` for ``duration_s``, fed by UDP datagrams.

    ``source``: a bound socket (:func:`bind_receiver`) or ``(host, port)`` to bind.
    ``scenario`` supplies the controller (:class:`~armsync.controller.SyncController`,
    ``backend``) and the simulated follower (its ``[plant]``, MuJoCo or the ODE, at the
    simulator's initial state: IK of ``initial.x``, at rest); ``rate_hz`` defaults to its
    ``sample_rate_hz``. A datagram carries the leader's ``n_m`` joints (one of another
    width is ``bad``); ``q``, ``dq`` and the torque have the follower's ``n``. Both are
    called once first (compiled code loaded), then ``on_ready()``, if given, and the loop
    starts at the first valid datagram (waiting up to ``wait_s``). Each tick, on a grid
    of deadlines ``t0 + k / rate_hz`` (a late tick is not skipped: the next ones catch up,
    so the mean period stays ``1 / rate_hz``; a tick that wakes after the next deadline
    is counted as late):

    1. advance the follower to the tick's wall time, last torque held (:func:`advance`:
       in steps of about ``1 / rate_hz``; a MuJoCo plant by whole timesteps, the plant's
       time within one timestep of the wall clock);
    2. drain the socket (:class:`Inbox`), keeping the newest sample;
    3. ``command(t, q_m, q, dq)`` with ``t`` the time since ``t0`` and ``q_m = None`` when
       no new sample came (the watchdog then holds the last one, and enters safe mode
       after ``safety.leader_timeout_s``).

    Returns the per-tick records and :func:`~armsync.live.stats.summarize` of them. The
    garbage collector is off during the loop. A :class:`~armsync.controller.NonFiniteCommand`
    ends the loop (it propagates).
    """
    from armsync.controller import SyncController
    from armsync.engines.state import initial_state, split_sizes, state_sizes
    from armsync.plants import make_plant

    rate = scenario.simulation.sample_rate_hz if rate_hz is None else rate_hz
    if not (math.isfinite(rate) and rate > 0 and math.isfinite(duration_s) and duration_s > 0):
        raise ValueError("rate_hz, duration_s: must be finite numbers > 0")
    if isinstance(source, socket.socket):
        sock, own = source, False
    else:  # bound here: closed at the end
        sock, own = bind_receiver(*source), True
    ctrl = SyncController(scenario, backend=backend)
    n_m, n = ctrl.n_m, ctrl.n
    # the simulator's y(0): q_m0 (a recorded leader: its first sample), q0 and dq0 = 0
    q_m0, _, _, _, q0, dq0 = split_sizes(initial_state(scenario), *state_sizes(scenario))
    hw = scenario.plant
    quantum = hw.timestep if hw.backend == "mujoco" else 0.0

    def plant() -> Any:
        return make_plant(scenario.follower, q0, dq0, backend=hw.backend,
                          timestep=hw.timestep, integrator=hw.integrator,
                          substeps=scenario.simulation.plant_substeps, name="follower")

    # warm up (compiled code is loaded or compiled at the first call), then start afresh
    follower = plant()
    tau = ctrl.command(0.0, q_m0, follower.q, follower.dq)
    sizes = (q_m0.size, follower.q.size, follower.dq.size, np.shape(tau))
    if sizes != (n_m, n, n, (n,)):
        raise ValueError(f"sizes: q_m {sizes[0]}, q {sizes[1]}, dq {sizes[2]}, tau "
                         f"{sizes[3]}; expected n_m = {n_m} and n = {n}")
    follower.step(tau, 1.0 / rate)
    ctrl.reset()
    follower = plant()

    N, T = max(1, round(duration_s * rate)), 1.0 / rate
    rec = {"t": np.full(N, np.nan), "period_s": np.full(N, np.nan),
           "step_s": np.full(N, np.nan), "busy_s": np.full(N, np.nan),
           "age_s": np.full(N, np.nan), "seq": np.full(N, -1, dtype=np.int64),
           "q_m": np.full((N, n_m), np.nan), "q": np.full((N, n), np.nan),
           "dq": np.full((N, n), np.nan), "tau": np.full((N, n), np.nan)}
    inbox = Inbox(sock, n_m)
    if on_ready is not None:
        on_ready()
    sample: Sample | None = inbox.wait(wait_s)
    stamp = math.nan
    tau = np.zeros(n)
    late = 0
    enabled = gc.isenabled()
    gc.disable()
    try:
        t0 = prev = time.perf_counter()
        t_plant = 0.0  # the follower's time since t0
        for k in range(N):
            now = sleep_until(t0 + k * T, spin_s)
            late += now > t0 + (k + 1) * T  # woke after the next tick's deadline
            if k:  # the torque held since the last tick, in steps of about one period
                t_plant += advance(follower, tau, now - t0 - t_plant, T, quantum)
                sample = inbox.drain()
                rec["period_s"][k] = now - prev
            q, dq = follower.q, follower.dq
            if sample is not None:
                rec["seq"][k], stamp, rec["q_m"][k] = sample
            mono = time.monotonic()
            c0 = time.perf_counter()
            tau = ctrl.command(now - t0, None if sample is None else sample[2], q, dq)
            c1 = time.perf_counter()
            rec["t"][k], rec["step_s"][k], rec["age_s"][k] = now - t0, c1 - c0, mono - stamp
            rec["q"][k], rec["dq"][k], rec["tau"][k] = q, dq, tau
            prev = now
            rec["busy_s"][k] = time.perf_counter() - now
    finally:
        if enabled:
            gc.enable()
        address = sock.getsockname()
        if own:
            sock.close()
    return summarize(scenario, ctrl, inbox, rec, rate_hz=rate, late=late,
                     backend=ctrl.backend, address=address)


def demo(scenario: str = "paper", *, duration_s: float = 1.0, rate_hz: float = 1000.0,
         tail_s: float = 0.2, backend: Backend = "auto", wait_s: float = 120.0,
         recording_rate: bool = False) -> LiveRun:
    """Both sides on 127.0.0.1: a sender subprocess, the receiver here (``tail_s`` longer).

    ``scenario`` (a built-in name or a file) is loaded by both processes; the sender
    replays its leader for ``duration_s`` (:func:`stream_leader`: the simulated run, or
    the recording held at ``rate_hz``, or with ``recording_rate`` at its own stamps),
    the receiver runs ``duration_s + tail_s`` at ``rate_hz`` from the first datagram, so
    the watchdog's safe mode after the stream ends shows. The sender starts when the
    receiver is ready.
    """
    from armsync.scenario import load_scenario

    sc = load_scenario(scenario)
    with bind_receiver("127.0.0.1", 0) as sock:
        cmd = [sys.executable, "-m", "armsync.live.udp", "--role", "sender", "--port",
               str(sock.getsockname()[1]), "--scenario", scenario, "--rate", repr(rate_hz),
               "--duration", repr(duration_s)] + ["--recording-rate"] * recording_rate
        senders: list[subprocess.Popen[bytes]] = []
        try:
            run = run_receiver(sock, sc, duration_s=duration_s + tail_s, rate_hz=rate_hz,
                               backend=backend, wait_s=wait_s,
                               on_ready=lambda: senders.append(subprocess.Popen(cmd)))
        except BaseException:
            for sender in senders:
                sender.kill()
                sender.wait()
            raise
        for sender in senders:
            if sender.wait(timeout=60.0):
                raise RuntimeError(f"the sender exited with status {sender.returncode}")
    return run


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m armsync.live.udp``: the sender, the receiver, or both (``--demo``)."""
    p = argparse.ArgumentParser(prog="python -m armsync.live.udp", description=__doc__.split(
        "\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--role", choices=("sender", "receiver"), default="receiver")
    p.add_argument("--demo", action="store_true",
                   help="run a sender subprocess and the receiver on 127.0.0.1")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=9870)
    p.add_argument("--scenario", default="paper", help="built-in name or TOML file")
    p.add_argument("--samples", help="sender: joint positions (N, n) from a .npy file")
    p.add_argument("--rate", type=float, default=1000.0, help="[Hz] (default 1000)")
    p.add_argument("--recording-rate", action="store_true",
                   help="sender: a recorded leader at its own stamps, not held at --rate")
    p.add_argument("--duration", type=float, default=2.0, help="[s] (default 2)")
    p.add_argument("--backend", default="auto", choices=("auto", "numba", "fused", "numpy"),
                   help="receiver: the SyncController backend")
    p.add_argument("--wait", type=float, default=60.0,
                   help="receiver: seconds to wait for the first datagram")
    a = p.parse_args(argv)
    if a.demo:
        print(format_table(demo(a.scenario, duration_s=a.duration, rate_hz=a.rate,
                                backend=a.backend, recording_rate=a.recording_rate)))
        return 0
    from armsync.scenario import load_scenario

    if a.role == "sender":
        leader = np.load(a.samples) if a.samples else load_scenario(a.scenario)
        rate = None if a.recording_rate else a.rate
        sent = stream_leader((a.host, a.port), leader, rate, a.duration)
        how = "at the recording's stamps" if rate is None else f"at {rate:g} Hz"
        print(f"sent {sent} samples to {a.host}:{a.port} {how}")
        return 0
    run = run_receiver((a.host, a.port), load_scenario(a.scenario), duration_s=a.duration,
                       rate_hz=a.rate, backend=a.backend, wait_s=a.wait)
    print(format_table(run))
    return 0


if __name__ == "__main__":
    sys.exit(main())
