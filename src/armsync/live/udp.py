"""The leader's joint positions over UDP, and a fixed-rate loop of the controller fed by them.

:func:`stream_leader` (:mod:`armsync.live.sender`) is the leader's side: it replays joint
positions (a scenario's simulated run, a scenario's recorded leader held at the rate or at
its own stamps, or any array) on deadlines, one datagram of :mod:`armsync.live.wire` per
sample (:func:`encode`: ``seq``, ``stamp``, the leader's ``n_m`` positions ``q_m``, little
endian).
:func:`run_receiver` is the follower's side: every tick of a fixed-rate loop it drains a
non-blocking socket, keeps the newest sample, calls
:meth:`armsync.live.controller.SyncController.command` (with ``None`` when no new sample came,
so that the controller's watchdog sees the silence), and advances the scenario's follower
(``n`` joints, :func:`armsync.engines.plants.make_plant` with its ``[plant]``, MuJoCo or the ODE,
as the sampled simulator does) by the measured period.
The receiver takes datagrams under the peer rule of :mod:`armsync.live.guard` (one
peer, a sequence window, plausible positions, a bound on the datagrams read per tick, an
optional shared key): a datagram it drops never reaches the controller.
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
import gc
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from armsync.config.files import load_scenario
from armsync.config.scenario import Scenario
from armsync.errors import InputError
from armsync.fast.backend import Backend
from armsync.live.controller import SyncController
from armsync.live.guard import (
    Guard,
    guard_for,
    parse_peer,
    read_key,
)
from armsync.live.options import (
    PROG,
    check_options,
    parser,
    resolve_option,
    scenario_option,
    send,
)
from armsync.live.sender import (
    SPIN_S,
    check_port,
    leader_samples,
    leader_stream,
    sleep_until,
    stream_leader,
    udp_address,
)
from armsync.live.stats import LiveRun, format_table, summarize
from armsync.live.wire import Inbox, Sample, decode, encode, newer
from armsync.loop.state import initial_state, split_sizes, state_sizes
from armsync.models.base import Array

__all__ = ["Guard", "Inbox", "LiveRun", "advance", "bind_receiver", "check_port", "decode",
           "demo", "encode", "format_table", "guard_for", "leader_samples", "leader_stream",
           "newer", "run_receiver", "sleep_until", "stream_leader"]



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
    """A non-blocking UDP socket bound to ``host:port`` (``port = 0``: any free port).

    A port outside 0..65535 raises ``ValueError``.
    """
    family, addr = udp_address(host, check_port(port, any_free=True))
    sock = socket.socket(family, socket.SOCK_DGRAM)
    sock.bind(addr)
    sock.setblocking(False)
    return sock


def run_receiver(source: socket.socket | tuple[str, int], scenario: Scenario, *,
                 duration_s: float, rate_hz: float | None = None, backend: Backend = "auto",
                 wait_s: float = 10.0, spin_s: float = SPIN_S,
                 on_ready: Callable[[], object] | None = None,
                 guard: Guard | None = None) -> LiveRun:
    """Run the controller at ``rate_hz`` for ``duration_s``, fed by UDP datagrams.

    ``source``: a bound socket (:func:`bind_receiver`) or ``(host, port)`` to bind.
    ``scenario`` supplies the controller (:class:`~armsync.live.controller.SyncController`,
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
    2. drain the socket (:class:`Inbox` under ``guard``, by default
       :func:`~armsync.live.guard.guard_for` the scenario's leader: the first sender is
       the peer, no key), keeping the newest acceptable sample;
    3. ``command(t, q_m, q, dq)`` with ``t`` the time since ``t0`` and ``q_m = None`` when
       no new sample came (the watchdog then holds the last one, and enters safe mode
       after ``safety.leader_timeout_s``).

    Returns the per-tick records and :func:`~armsync.live.stats.summarize` of them. The
    garbage collector is off during the loop. A :class:`~armsync.live.controller.NonFiniteCommand`
    ends the loop (it propagates).
    """
    from armsync.engines.plants import make_plant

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
           "dq": np.full((N, n), np.nan), "tau": np.full((N, n), np.nan),
           "read": np.zeros(N, dtype=np.int64)}
    if guard is None:
        guard = receiver_guard(scenario)
    inbox = Inbox(sock, n_m, guard)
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
                rec["period_s"][k], rec["read"][k] = now - prev, inbox.read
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


def receiver_guard(scenario: Scenario, **settings: Any) -> Guard:
    """:func:`~armsync.live.guard.guard_for` the scenario's leader (``settings``: the rest).

    A recorded leader's ``joint_limit_tolerance`` is the margin beyond its joint limits.
    """
    tolerance = getattr(scenario.recording, "joint_limit_tolerance", None)
    if tolerance is not None:
        settings.setdefault("limit_margin", float(tolerance))
    return guard_for(scenario.leader, **settings)


def demo(scenario: str = "paper", *, duration_s: float = 1.0, rate_hz: float = 1000.0,
         tail_s: float = 0.2, backend: Backend = "auto", wait_s: float = 120.0,
         recording_rate: bool = False, key: bytes | None = None) -> LiveRun:
    """Both sides on 127.0.0.1: a sender subprocess, the receiver here (``tail_s`` longer).

    ``scenario`` (a built-in name or a file) is loaded by both processes; the sender
    replays its leader for ``duration_s`` (:func:`stream_leader`: the simulated run, or
    the recording held at ``rate_hz``, or with ``recording_rate`` at its own stamps),
    the receiver runs ``duration_s + tail_s`` at ``rate_hz`` from the first datagram, so
    the watchdog's safe mode after the stream ends shows. The sender starts when the
    receiver is ready. With ``key``, both sign and check (the sender reads it from a
    temporary file of mode 0600, never from its command line).
    """
    sc = load_scenario(scenario)
    with bind_receiver("127.0.0.1", 0) as sock, tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "armsync.live.udp", "--role", "sender", "--port",
               str(sock.getsockname()[1]), "--scenario", scenario, "--rate", repr(rate_hz),
               "--duration", repr(duration_s)] + ["--recording-rate"] * recording_rate
        if key is not None:
            path = os.path.join(tmp, "key")
            with open(os.open(path, os.O_WRONLY | os.O_CREAT, 0o600), "wb") as f:
                f.write(key)
            cmd += ["--key-file", path]
        senders: list[subprocess.Popen[bytes]] = []
        try:
            run = run_receiver(sock, sc, duration_s=duration_s + tail_s, rate_hz=rate_hz,
                               backend=backend, wait_s=wait_s,
                               on_ready=lambda: senders.append(subprocess.Popen(cmd)),
                               guard=receiver_guard(sc, key=key))
        except BaseException:
            for sender in senders:
                sender.kill()
                sender.wait()
            raise
        for sender in senders:
            if sender.wait(timeout=60.0):
                raise RuntimeError(f"the sender exited with status {sender.returncode}")
    return run


def _receiver(a: argparse.Namespace, key: bytes | None) -> int:
    sc = scenario_option(a.scenario)
    settings: dict[str, Any] = {"key": key, "seq_window": a.seq_window,
                                "max_per_tick": a.max_per_tick}
    if a.peer is not None:
        try:
            settings["peer"] = parse_peer(a.peer)
        except ValueError as exc:
            raise InputError(f"--peer: {exc}") from None
    if a.max_speed is not None:
        settings["max_speed"] = a.max_speed
    guard = receiver_guard(sc, **settings)
    resolve_option(a.host, a.port)
    try:
        sock = bind_receiver(a.host, a.port)
    except OSError as exc:
        raise InputError(f"--port {a.port}: cannot listen on {a.host}:{a.port} "
                         f"({exc.strerror or exc})") from None
    with sock:
        try:
            run = run_receiver(sock, sc, duration_s=a.duration, rate_hz=a.rate,
                               backend=a.backend, wait_s=a.wait, guard=guard)
        except TimeoutError as exc:
            raise InputError(f"--wait {a.wait:g}: {exc}; is a sender running (--role "
                             f"sender --port {sock.getsockname()[1]})?") from None
    print(format_table(run))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m armsync.live.udp``: the sender, the receiver, or both (``--demo``).

    A bad option prints one line, ``python -m armsync.live.udp: error: ...`` naming it,
    and returns 2 (as ``armsync`` does with an :class:`~armsync.errors.InputError`).
    """
    a = parser().parse_args(argv)
    try:
        check_options(a)
        try:
            key = read_key(a.key_file)
        except ValueError as exc:
            raise InputError(f"--key-file: {exc}" if a.key_file else str(exc)) from None
        if a.demo:
            scenario_option(a.scenario)
            print(format_table(demo(a.scenario, duration_s=a.duration, rate_hz=a.rate,
                                    backend=a.backend, recording_rate=a.recording_rate,
                                    key=key)))
            return 0
        return send(a, key) if a.role == "sender" else _receiver(a, key)
    except InputError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
