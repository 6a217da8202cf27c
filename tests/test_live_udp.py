"""Live use (armsync.live): the UDP wire format, the inbox's order, and a real 1 kHz loop.

The loop test runs a sender subprocess (``python -m armsync.live.udp --role sender``) on
127.0.0.1 and the receiver here, for 1.3 s at 1 kHz, with the paper scenario and with
so101-to-ur5 (a recorded leader, n_m != n, MuJoCo). What it checks holds however the
machine's load delays the processes (its counters account for every datagram and tick;
the watchdog's stop is the tick its rule names); speed is measured in docs/embedding.md,
not here.
"""

from __future__ import annotations

import dataclasses
import math
import select
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.config import Scenario
from armsync.live.stats import RECORDS
from armsync.live.udp import advance, bind_receiver, leader_stream, run_receiver
from armsync.live.wire import HEADER, SEQ_MOD, Inbox, decode, encode, newer

RATE_HZ = 1000.0
#: Samples the sender streams (1 s at 1 kHz), and the receiver's extra time after them.
SENT = 1000
TAIL_S = 0.3
#: The watchdog's timeout in the loop test: the scenario's 20 ms is shorter than a stall
#: of the sender process on a loaded 2-core machine; the behaviour tested is the same.
TIMEOUT_S = 0.1
#: The first sample used is among the first few (the sender starts when the loop is ready).
FIRST_SEQ = 50


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def all_accounted_for(s: dict[str, float], seq: np.ndarray) -> None:
    """Datagrams ``0 .. seq[-1]`` (the newest used) were each read or dropped by the kernel.

    Loopback loses none, but the socket's buffer fills while the receiver is stalled (a
    loaded machine); the kernel counts what it drops (``overflow``: SO_RXQ_OVFL, Linux).
    """
    assert s["received"] + s["overflow"] == seq[-1] + 1, s
    assert s["received_fraction"] == min(1.0, s["received"] / (seq[-1] - seq[0] + 1))


def watchdog_entry(t: np.ndarray, present: np.ndarray, timeout: float, max_missed: int) -> int:
    """The tick at which the watchdog's rule enters safe mode (``len(t)``: none).

    armsync.control.safety.watchdog, from the records: no valid sample for more than
    ``timeout`` (from the first tick if none came), more than ``max_missed`` ticks in a
    row without one, or a gap of more than ``timeout`` between two ticks.
    """
    since, missed = t[0], 0
    for k in range(len(t)):
        since, missed = (t[k], 0) if present[k] else (since, missed + 1)
        gap = t[k] - t[k - 1] if k else 0.0
        if t[k] - since > timeout or missed > max_missed or gap > timeout:
            return k
    return len(t)


def test_a_datagram_carries_seq_stamp_and_positions_bit_for_bit() -> None:
    q = np.array([-0.0, 5e-324, np.nan, np.inf, 1.0 / 3.0, -2.718281828459045])
    data = encode(SEQ_MOD + 7, 12.5, q)
    assert len(data) == HEADER.size + 8 * q.size == 60
    seq, stamp, back = decode(data, q.size)
    assert (seq, stamp) == (7, 12.5)  # modulo 2**32
    assert np.array_equal(_bits(back), _bits(q))
    seq2, stamp2, back2 = decode(data)  # n inferred from the length
    assert (seq2, stamp2) == (7, 12.5) and np.array_equal(_bits(back2), _bits(q))
    assert data[:4] == (7).to_bytes(4, "little")  # little endian on any host


def test_bad_datagrams_are_refused_with_a_clear_error() -> None:
    good = encode(1, 0.5, np.array([0.1, 0.2]))
    with pytest.raises(ValueError, match=r"datagram of 28 bytes: expected 36 \(12 \+ 8 x 3"):
        decode(good, 3)
    for data in (good[:-1], good[:12], b""):
        with pytest.raises(ValueError, match="12 \\+ 8 n bytes"):
            decode(data)
    for stamp in (math.nan, math.inf):
        bad = HEADER.pack(2, stamp) + np.zeros(2).tobytes()
        with pytest.raises(ValueError, match="datagram 2: the stamp is not finite"):
            decode(bad, 2)
        with pytest.raises(ValueError, match="stamp: must be finite"):
            encode(2, stamp, np.zeros(2))
    with pytest.raises(ValueError, match="q_m: expected a vector"):
        encode(3, 0.0, np.zeros((2, 2)))


def test_sequence_order_wraps_at_2_to_the_32() -> None:
    assert newer(5, 4) and not newer(4, 5) and not newer(4, 4)
    assert newer(0, SEQ_MOD - 1) and newer(3, SEQ_MOD - 2) and not newer(SEQ_MOD - 1, 0)


def test_the_inbox_keeps_the_newest_and_counts_old_and_bad_datagrams() -> None:
    with bind_receiver("127.0.0.1", 0) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        inbox = Inbox(rx, 2)
        assert inbox.drain() is None

        def send(*items: int | bytes) -> None:
            for item in items:
                tx.sendto(item if isinstance(item, bytes) else
                          encode(item, float(item), 0.01 * np.array([item, -item], float)),
                          rx.getsockname())
            assert select.select([rx], [], [], 60.0)[0], "awaited the datagrams on loopback"

        send(5, 3, b"garbage", 7, 6)
        seq, stamp, q = inbox.drain()  # type: ignore[misc]
        assert (seq, stamp, q.tolist()) == (7, 7.0, [0.07, -0.07])
        assert (inbox.received, inbox.superseded, inbox.out_of_order, inbox.bad) == (4, 3, 0, 1)
        send(4, encode(9, 9.0, np.zeros(3)), 10)  # one late, one of the wrong size
        assert inbox.drain()[0] == 10  # type: ignore[index]
        assert (inbox.received, inbox.out_of_order, inbox.bad, inbox.span) == (6, 1, 2, 4)
        assert inbox.drain() is None


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    sc = armsync.load_scenario("paper")
    return dataclasses.replace(sc, safety=dataclasses.replace(sc.safety,
                                                              leader_timeout_s=TIMEOUT_S))


def leader_positions(sc: Scenario, count: int) -> np.ndarray:
    """The leader on its desired path (IK of x_d(t)), one row per 1 / RATE_HZ."""
    return np.array([sc.leader.inverse_kinematics(sc.path(k / RATE_HZ)[0])
                     for k in range(count)])


@pytest.fixture(scope="module")
def live(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> tuple:
    samples = leader_positions(scenario, SENT)
    path = Path(tmp_path_factory.mktemp("live")) / "q_m.npy"
    np.save(path, samples)
    with bind_receiver("127.0.0.1", 0) as sock:
        port = sock.getsockname()[1]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:  # two bad ones first
            tx.sendto(b"\x00" * 27, ("127.0.0.1", port))
            tx.sendto(HEADER.pack(0, math.nan) + samples[0].tobytes(), ("127.0.0.1", port))
        cmd = [sys.executable, "-m", "armsync.live.udp", "--role", "sender", "--port",
               str(port), "--samples", str(path), "--rate", str(RATE_HZ)]
        senders: list[subprocess.Popen[str]] = []
        try:  # numpy backend: no compile time on a cold numba cache
            run = run_receiver(sock, scenario, duration_s=SENT / RATE_HZ + TAIL_S,
                               rate_hz=RATE_HZ, backend="numpy", wait_s=60.0,
                               on_ready=lambda: senders.append(subprocess.Popen(
                                   cmd, stdout=subprocess.PIPE, text=True)))
        finally:
            out = [p.communicate(timeout=60.0)[0] for p in senders]
    assert len(senders) == 1 and senders[0].returncode == 0 and f"sent {SENT} samples" in out[0]
    return run, samples


def test_most_datagrams_arrive_and_are_the_sent_positions_bit_for_bit(live: tuple) -> None:
    run, samples = live
    s, r = run.stats, run.records
    assert s["received"] <= SENT
    assert s["bad"] == 2  # the two bad datagrams were counted and dropped
    assert 0 <= s["lost"] <= SENT - s["received"]
    used = r["seq"] >= 0
    seq = r["seq"][used]
    assert seq[0] < FIRST_SEQ and np.all(np.diff(seq) > 0)  # the first few, never back
    all_accounted_for(s, seq)
    assert s["new_samples"] == used.sum() and s["received"] - s["dropped"] == used.sum()
    assert np.array_equal(_bits(r["q_m"][used]), _bits(samples[seq]))
    assert np.all(np.isnan(r["q_m"][~used]))


def test_the_loop_commands_finite_torques_then_the_watchdog_stops_the_follower(
        live: tuple, scenario: Scenario) -> None:
    run, _ = live
    s, r = run.stats, run.records
    assert np.all(np.isfinite(r["tau"])) and np.all(np.isfinite(r["q"]))
    # safe mode at the tick the watchdog's rule names, after the stream (latched)
    max_missed = math.floor(TIMEOUT_S * scenario.simulation.sample_rate_hz + 1e-9) + 1
    entry = watchdog_entry(r["t"], r["seq"] >= 0, TIMEOUT_S, max_missed)
    assert entry < len(r["t"]) and s["safe_mode_s"] == r["t"][entry], (run.events, s)
    assert s["safe_mode_s"] > s["last_sample_s"], (run.events, s)
    assert [e["event"] for e in run.events] == ["safe-mode"], run.events
    assert "leader sample" in str(run.events[0]["reason"])  # the timeout or the count
    model, damping = scenario.controller_follower, scenario.safety.stop_damping
    stop = np.array([model.gravity(q) - damping * dq for q, dq in zip(r["q"], r["dq"],
                                                                      strict=True)])
    safe = r["t"] >= s["safe_mode_s"]
    assert safe.sum() == len(r["t"]) - entry  # in safe mode from there to the end
    np.testing.assert_allclose(r["tau"][safe], stop[safe], rtol=1e-12, atol=1e-12)
    streaming = r["t"] <= s["last_sample_s"]
    gap = np.abs(r["tau"][streaming] - stop[streaming]).max(axis=1)
    assert np.all(gap > 1e-6), (np.flatnonzero(gap <= 1e-6), s)  # the laws ran
    assert s["leader_samples_missed"] >= safe.sum()


def test_the_statistics_are_there_and_sane(live: tuple) -> None:
    run, _ = live
    s, r = run.stats, run.records
    assert set(r) == set(RECORDS)
    n_ticks = round((SENT / RATE_HZ + TAIL_S) * RATE_HZ)
    assert s["ticks"] == len(r["t"]) == n_ticks and 0 <= s["late_ticks"] < n_ticks
    # on the grid t0 + k / rate: no tick before its deadline; late = woken after the next
    # deadline (a 1 ns margin: rounding); the mean period over every tick. (How late, a
    # matter of the machine's load, is measured in docs/embedding.md.)
    deadline = np.arange(n_ticks) / RATE_HZ
    assert np.all(r["t"] >= deadline - 1e-9), np.flatnonzero(r["t"] < deadline - 1e-9)
    late_after = r["t"] - (deadline + 1 / RATE_HZ)
    assert np.sum(late_after > 1e-9) <= s["late_ticks"] <= np.sum(late_after > -1e-9), s
    assert s["period_mean_ms"] == pytest.approx(1e3 * (r["t"][-1] - r["t"][0]) / (n_ticks - 1),
                                                rel=1e-9)  # the mean over every tick
    assert 0 <= s["period_std_ms"] and s["period_mean_ms"] <= s["period_p99_ms"] \
        <= s["period_max_ms"]
    assert 0 < s["step_mean_us"] <= s["step_max_us"] and s["step_p99_us"] <= s["step_max_us"]
    assert np.all(np.diff(r["t"]) > 0) and 0.0 <= r["t"][0] < 1.0 / RATE_HZ
    age = r["age_s"][r["t"] <= s["last_sample_s"]]
    assert np.all(age >= 0.0)  # stamp and receiver: the same monotonic clock
    assert 0 <= s["stale_ticks"] < s["ticks"] and s["age_mean_ms"] <= s["age_max_ms"]
    assert math.isfinite(s["sync_error_m"]) and s["sync_error_m"] > 0


#: so101-to-ur5 (a recorded SO-101 leader, 5 joints, 30 fps; a 6-joint UR5 in MuJoCo, tool
#: position mapped by [mapping]): 1 s streamed by the hold at 1 kHz, the loop 0.3 s longer.
SO101_SENT = 1000
#: The recording's stamps are float32-rounded seconds; a stamp within this of a tick has passed.
STAMP_TOL = 1e-9
#: |x - (A x_m + o)| at the last sample [m]: armsync.simulate gives 0.0246 at t = 0.999 s,
#: five live runs 0.0243-0.0250; a factor 2 either way. The mapping's offset alone is
#: 0.47 m, so an unmapped leader would fail this.
SYNC_MIN_M, SYNC_MAX_M = 0.012, 0.05


@pytest.fixture(scope="module")
def so101() -> tuple:
    sc = armsync.load_scenario("so101-to-ur5")
    with bind_receiver("127.0.0.1", 0) as sock:
        cmd = [sys.executable, "-m", "armsync.live.udp", "--role", "sender", "--port",
               str(sock.getsockname()[1]), "--scenario", "so101-to-ur5", "--rate",
               str(RATE_HZ), "--duration", str(SO101_SENT / RATE_HZ)]
        senders: list[subprocess.Popen[str]] = []
        try:
            run = run_receiver(sock, sc, duration_s=SO101_SENT / RATE_HZ + TAIL_S,
                               rate_hz=RATE_HZ, backend="numpy", wait_s=60.0,
                               on_ready=lambda: senders.append(subprocess.Popen(
                                   cmd, stdout=subprocess.PIPE, text=True)))
        finally:
            out = [p.communicate(timeout=60.0)[0] for p in senders]
    assert senders[0].returncode == 0 and f"sent {SO101_SENT} samples" in out[0], out
    return sc, run


def test_a_recorded_leader_streams_held_over_udp_to_a_mujoco_follower_of_other_size(
        so101: tuple) -> None:
    sc, run = so101
    s, r = run.stats, run.records
    n_m, n = 5, 6  # SO-101 without its gripper; UR5
    assert (sc.leader.n, sc.follower.n) == (n_m, n)
    assert r["q_m"].shape[1] == n_m and r["q"].shape[1] == r["dq"].shape[1] == n
    assert r["tau"].shape[1] == n and np.all(np.isfinite(r["tau"]))
    # the datagrams: the recording held at k / 1 kHz (the latest stamp passed), bit for bit
    data = sc.recording.data
    held = np.array([np.flatnonzero(data.t <= k / RATE_HZ + STAMP_TOL)[-1]
                     for k in range(SO101_SENT)])
    assert held[0] == 0 and held[-1] == 29  # 1 s of a 30 fps recording
    assert s["received"] <= SO101_SENT
    assert s["bad"] == 0 and 0 <= s["lost"] <= SO101_SENT - s["received"]
    used = r["seq"] >= 0
    seq = r["seq"][used]
    assert seq[0] < FIRST_SEQ and seq[-1] < SO101_SENT and np.all(np.diff(seq) > 0)
    all_accounted_for(s, seq)
    assert np.array_equal(_bits(r["q_m"][used]), _bits(data.q[held[seq]]))
    # the follower is the scenario's plant at the simulator's start: IK of initial.x, at rest
    q0 = sc.follower.inverse_kinematics(np.asarray(sc.initial.x))
    np.testing.assert_allclose(r["q"][0], q0, rtol=0, atol=1e-12)
    assert np.all(r["dq"][0] == 0.0) and np.all(np.isfinite(r["q"]))
    # the sync error: against the MAPPED leader, in the follower's position coordinates
    last = np.flatnonzero(used)[-1]
    x = sc.follower.fk(r["q"][last])
    x_m = sc.leader.fk(r["q_m"][last])
    wm = sc.workspace_map
    assert s["sync_error_m"] == pytest.approx(np.linalg.norm(x - (wm.A @ x_m + wm.o)),
                                              rel=1e-12)
    assert SYNC_MIN_M < s["sync_error_m"] < SYNC_MAX_M < np.linalg.norm(x - x_m), s
    # streamed at 1 kHz, the 30 fps recording has no gap: safe mode only after the stream
    assert [e["event"] for e in run.events] == ["safe-mode"], run.events
    assert s["safe_mode_after_last_ms"] >= 0.0, (run.events, s)


def test_a_recording_streams_at_its_own_stamps_if_asked(so101: tuple) -> None:
    sc, _ = so101
    data = sc.recording.data
    times, rows = leader_stream(sc, None, 1.0)
    assert len(times) == 30 and np.array_equal(times, data.t[:30] - data.t[0])
    assert np.array_equal(_bits(rows), _bits(data.q[:30]))
    with pytest.raises(ValueError, match="needs a scenario with a recorded leader"):
        leader_stream(np.zeros((3, 2)), None, 1.0)


def test_a_mujoco_follower_keeps_to_the_wall_clock_over_short_and_long_periods(
        so101: tuple) -> None:
    from armsync.engines.plants import MujocoPlant, make_plant

    sc, _ = so101
    hw = sc.plant
    q0 = sc.follower.inverse_kinematics(np.asarray(sc.initial.x))
    plant = make_plant(sc.follower, q0, np.zeros(sc.follower.n), backend=hw.backend,
                       timestep=hw.timestep, integrator=hw.integrator,
                       substeps=sc.simulation.plant_substeps, name="follower")
    assert isinstance(plant, MujocoPlant)
    tau = sc.follower.gravity(q0)
    wall = t_plant = 0.0
    # catch-up ticks after a stall (0.2 ms), the stall itself, and a slow loop
    for period in [0.2e-3] * 5 + [4.3e-3] + [0.7e-3] * 7 + [1e-3] * 3:
        wall += period
        t_plant += advance(plant, tau, wall - t_plant, 1.0 / RATE_HZ, hw.timestep)
        assert wall - hw.timestep < plant.data.time <= wall + 1e-12, (wall, plant.data.time)
    assert plant.data.time == pytest.approx(t_plant, abs=1e-12)
