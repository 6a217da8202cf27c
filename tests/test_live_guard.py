"""The UDP peer rule (issue 29, armsync.live.guard): nothing lost, nobody in.

Real sockets on loopback: the receiver on 127.0.0.1, the genuine leader on 127.0.0.1,
a foreign sender on 127.0.0.3 (Linux routes all of 127/8 to lo). The loop tests run a
small sender script (socket and struct only, so it starts at once) that streams the
leader at 1 kHz and interferes as told, and the receiver here for about half a second.
"""

from __future__ import annotations

import dataclasses
import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.config import Scenario
from armsync.live.guard import KEY_ENV, MAX_PER_TICK, Guard, guard_for, parse_peer, read_key
from armsync.live.stats import LiveRun, format_table
from armsync.live.udp import bind_receiver, run_receiver, stream_leader
from armsync.live.wire import HEADER, MAC_SIZE, SEQ_MOD, Inbox, decode, encode
from tests.test_live_udp import leader_positions

RATE_HZ = 1000.0
#: Samples the genuine leader sends (0.4 s at 1 kHz), and the loop's time after them.
SENT = 400
TAIL_S = 0.15
#: The watchdog's timeout (longer than a stall of a process on a loaded 2-core machine).
TIMEOUT_S = 0.1
#: The last sample used is among the last few sent.
LAST_SEQ_SLACK = 30
#: Loopback delivery time allowed before a drain [s].
DELIVERY_S = 0.05

#: The sender script: ``argv[1]`` is a JSON object (port, samples, and the interference).
SENDER = r"""
import json, socket, struct, sys, time
import numpy as np
cfg = json.loads(sys.argv[1])
q = np.load(cfg["samples"])
head = struct.Struct("<Id")
to = ("127.0.0.1", cfg["port"])
def dgram(seq, row):
    return head.pack(seq % 2**32, time.monotonic()) + np.asarray(row, "<f8").tobytes()
genuine = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
genuine.bind(("127.0.0.1", 0))
foreign = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
foreign.bind(("127.0.0.3", 0))
inject = {int(k): [bytes.fromhex(h) for h in v] for k, v in cfg.get("inject", {}).items()}
first, per_ms = cfg.get("foreign_from", len(q)), cfg.get("foreign_per_ms", 0)
t0 = time.perf_counter()
for k in range(len(q)):
    deadline = t0 + k / 1000.0
    while (left := deadline - time.perf_counter()) > 0:
        if left > 3e-4:
            time.sleep(left - 3e-4)
    genuine.sendto(dgram(k, q[k]), to)
    for data in inject.get(k, []):
        genuine.sendto(data, to)
    if k >= first:
        for j in range(per_ms):
            foreign.sendto(dgram(k + 1000 + j, q[k] + 0.5), to)
print("done")
"""


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    sc = armsync.load_scenario("paper")
    return dataclasses.replace(sc, safety=dataclasses.replace(sc.safety,
                                                              leader_timeout_s=TIMEOUT_S))


@pytest.fixture(scope="module")
def samples(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> tuple:
    q = leader_positions(scenario, SENT)
    path = Path(tmp_path_factory.mktemp("guard")) / "q_m.npy"
    np.save(path, q)
    return q, path


def _loop(scenario: Scenario, samples: tuple, **cfg: object) -> LiveRun:
    """The receiver's loop while the sender script streams ``samples`` as ``cfg`` says."""
    q, path = samples
    with bind_receiver("127.0.0.1", 0) as sock:
        cfg = {"port": sock.getsockname()[1], "samples": str(path), **cfg}
        senders: list[subprocess.Popen[str]] = []
        try:
            run = run_receiver(sock, scenario, duration_s=SENT / RATE_HZ + TAIL_S,
                               rate_hz=RATE_HZ, backend="numpy", wait_s=30.0,
                               on_ready=lambda: senders.append(subprocess.Popen(
                                   [sys.executable, "-c", SENDER, json.dumps(cfg)],
                                   stdout=subprocess.PIPE, text=True)))
        finally:
            out = [p.communicate(timeout=30.0)[0] for p in senders]
    assert senders[0].returncode == 0 and "done" in out[0]
    return run


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def _only_the_leader_moved_the_controller(run: LiveRun,
                                          q: np.ndarray) -> None:
    """Every sample the controller got is the leader's of its seq, bit for bit, to the end,
    and safe mode came only after the stream ended."""
    s, r = run.stats, run.records
    used = r["seq"] >= 0
    seq = r["seq"][used]
    assert np.all((0 <= seq) & (seq < SENT)) and np.all(np.diff(seq) > 0), seq
    assert np.array_equal(_bits(r["q_m"][used]), _bits(q[seq]))
    assert seq[-1] >= SENT - LAST_SEQ_SLACK, (seq[-1], s)
    assert s["safe_mode_after_last_ms"] >= 0.0, (run.events, s)  # not during the stream
    assert np.all(np.isfinite(r["tau"]))


def test_a_foreign_sender_is_dropped_and_the_leader_keeps_control(
        scenario: Scenario, samples: tuple) -> None:
    # 127.0.0.3 sends 3 datagrams per ms, sequence numbers 1000 ahead, positions 0.5 rad off
    run = _loop(scenario, samples, foreign_from=50, foreign_per_ms=3)
    s = run.stats
    _only_the_leader_moved_the_controller(run, samples[0])
    assert s["foreign"] > 0.5 * 3 * (SENT - 50), s  # most of them read, all dropped
    assert run.peer[0] == "127.0.0.1"
    assert s["out_of_order"] == 0 and s["implausible"] == 0
    assert "foreign" in format_table(run)


def test_a_far_sequence_jump_a_random_datagram_and_a_wild_position_are_dropped(
        scenario: Scenario, samples: tuple) -> None:
    q, _ = samples
    k = 100
    rng = np.random.default_rng(29)
    jump = encode(k + 2**31 - 100, 0.0, q[k])  # a plausible position, a far sequence number
    noise = rng.bytes(HEADER.size + 8 * 2)  # 28 random bytes: n = 2 joints
    wild = encode(k + 1, 0.0, np.array([1e300, q[k, 1]]))
    huge_step = encode(k + 2, 0.0, q[k] + 3.0)  # 3 rad in 2 ms
    run = _loop(scenario, samples, inject={str(k): [jump.hex(), noise.hex(), wild.hex(),
                                                     huge_step.hex()]})
    s = run.stats
    _only_the_leader_moved_the_controller(run, q)
    assert s["out_of_window"] >= 1 and s["implausible"] >= 2, s
    assert s["out_of_order"] + s["bad"] + s["out_of_window"] + s["implausible"] <= 6, s


def test_a_flood_is_read_at_most_max_per_tick(scenario: Scenario, samples: tuple) -> None:
    run = _loop(scenario, samples, foreign_from=20, foreign_per_ms=200)
    s, r = run.stats, run.records
    assert r["read"].max() <= MAX_PER_TICK and s["read_max"] == r["read"].max()
    assert s["capped_ticks"] > 0 and s["foreign"] > 0, s
    used = r["seq"] >= 0
    assert np.array_equal(_bits(r["q_m"][used]), _bits(samples[0][r["seq"][used]]))


# -- the inbox alone ------------------------------------------------------------------

def _pair(host: str = "127.0.0.1") -> socket.socket:
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind((host, 0))
    return tx


def _q(seq: int) -> np.ndarray:
    return np.array([1e-3 * seq, -1e-3 * seq])


def test_the_first_accepted_sender_is_the_peer_and_others_are_counted() -> None:
    with bind_receiver("127.0.0.1", 0) as rx, _pair() as a, _pair("127.0.0.3") as b:
        inbox = Inbox(rx, 2)
        a.sendto(b"junk", rx.getsockname())  # a bad datagram pins nobody
        b.sendto(encode(1, 0.0, _q(1)), rx.getsockname())
        time.sleep(DELIVERY_S)
        a.sendto(encode(2, 0.0, _q(2)), rx.getsockname())
        time.sleep(DELIVERY_S)
        assert inbox.drain()[0] == 1  # type: ignore[index]
        assert inbox.peer == b.getsockname() and inbox.bad == 1 and inbox.foreign == 1
        a.sendto(encode(3, 0.0, _q(3)), rx.getsockname())
        b.sendto(encode(4, 0.0, _q(4)), rx.getsockname())
        time.sleep(DELIVERY_S)
        assert inbox.drain()[0] == 4  # type: ignore[index]
        assert inbox.foreign == 2 and inbox.received == 2


def test_a_given_peer_takes_its_host_or_its_host_and_port() -> None:
    assert parse_peer("127.0.0.3") == ("127.0.0.3", None)
    assert parse_peer("localhost:9871") == ("127.0.0.1", 9871)
    for bad, why in (("127.0.0.3:70000", "1..65535"), (":9", "HOST"),
                     ("no.such.host.invalid", "does not resolve")):
        with pytest.raises(ValueError, match=why):
            parse_peer(bad)
    with bind_receiver("127.0.0.1", 0) as rx, _pair() as a, _pair("127.0.0.3") as b:
        inbox = Inbox(rx, 2, Guard(2, peer=("127.0.0.3", None)))
        a.sendto(encode(1, 0.0, _q(1)), rx.getsockname())
        b.sendto(encode(2, 0.0, _q(2)), rx.getsockname())
        time.sleep(DELIVERY_S)
        assert inbox.drain()[0] == 2 and inbox.foreign == 1  # type: ignore[index]
        inbox = Inbox(rx, 2, Guard(2, peer=("127.0.0.3", b.getsockname()[1] + 1)))
        b.sendto(encode(3, 0.0, _q(3)), rx.getsockname())
        time.sleep(DELIVERY_S)
        assert inbox.drain() is None and inbox.foreign == 1  # the host, not the port


def test_with_a_shared_key_only_signed_datagrams_pass() -> None:
    key = b"a shared secret"
    q = _q(5)
    plain = encode(5, 1.0, q)
    signed = encode(5, 1.0, q, key)
    assert signed[:-MAC_SIZE] == plain and len(signed) == len(plain) + MAC_SIZE == 60
    assert decode(signed, 2, key)[0] == 5
    with pytest.raises(ValueError, match=r"60 bytes: expected 68 \(12 \+ 8 x 3 joints \+ 32"):
        decode(signed, 3, key)
    with bind_receiver("127.0.0.1", 0) as rx, _pair() as tx:
        inbox = Inbox(rx, 2, Guard(2, key=key))
        for data in (plain, encode(6, 1.0, _q(6), b"another key"), signed[:-1] + b"\x00",
                     encode(7, 1.0, _q(7), key)):
            tx.sendto(data, rx.getsockname())
        time.sleep(DELIVERY_S)
        assert inbox.drain()[0] == 7  # type: ignore[index]
        assert (inbox.bad_key, inbox.received, inbox.bad) == (3, 1, 0)


def test_the_key_comes_from_a_file_or_the_environment(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(KEY_ENV, raising=False)
    assert read_key() is None
    (tmp_path / "k").write_bytes(b"  s3cret\n")
    assert read_key(tmp_path / "k") == b"s3cret"
    monkeypatch.setenv(KEY_ENV, "from-env")
    assert read_key() == b"from-env"
    (tmp_path / "empty").write_bytes(b"\n")
    with pytest.raises(ValueError, match="is empty"):
        read_key(tmp_path / "empty")
    with pytest.raises(ValueError, match="key file .*missing"):
        read_key(tmp_path / "missing")


def test_a_signed_stream_runs_the_loop_and_an_unsigned_intruder_is_counted(
        scenario: Scenario, samples: tuple, tmp_path: Path) -> None:
    q, path = samples
    key = b"k" * 32
    (tmp_path / "key").write_bytes(key)
    with bind_receiver("127.0.0.1", 0) as sock:
        port = sock.getsockname()[1]
        cmd = [sys.executable, "-m", "armsync.live.udp", "--role", "sender", "--port",
               str(port), "--samples", str(path), "--key-file", str(tmp_path / "key")]
        senders: list[subprocess.Popen[str]] = []

        def start() -> None:
            with _pair() as tx:
                tx.sendto(encode(0, 0.0, q[0]), ("127.0.0.1", port))  # unsigned
            senders.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True))

        try:
            run = run_receiver(sock, scenario, duration_s=SENT / RATE_HZ + TAIL_S,
                               rate_hz=RATE_HZ, backend="numpy", wait_s=60.0, on_ready=start,
                               guard=guard_for(scenario.leader, key=key))
        finally:
            out = [p.communicate(timeout=60.0)[0] for p in senders]
    assert senders[0].returncode == 0 and f"sent {SENT} samples" in out[0]
    assert run.stats["bad_key"] == 1 and run.stats["bad"] == 0
    _only_the_leader_moved_the_controller(run, q)


def test_the_sequence_window_wraps_and_refuses_a_far_jump() -> None:
    with bind_receiver("127.0.0.1", 0) as rx, _pair() as tx:
        inbox = Inbox(rx, 2, Guard(2, seq_window=100))

        def give(*seqs: int) -> int | None:
            for seq in seqs:
                tx.sendto(encode(seq, 0.0, np.zeros(2)), rx.getsockname())
            time.sleep(DELIVERY_S)
            got = inbox.drain()
            return None if got is None else got[0]

        assert give(SEQ_MOD - 2) == SEQ_MOD - 2
        assert give(1) == 1  # a wrap modulo 2**32: three steps ahead
        assert give(1 + 101, 1 + 2**31 - 100) is None and inbox.out_of_window == 2
        assert give(1 + 100) == 101  # the window's edge
        assert give(5) is None and inbox.out_of_order == 1  # behind: old, not a jump
        assert give(102) == 102 and inbox.span == 102 - (SEQ_MOD - 2) + SEQ_MOD + 1


def test_positions_must_be_plausible() -> None:
    g = Guard(2)  # no joint limits: |q| <= 1000 rad, 10 rad/s
    assert g.implausible(np.array([0.1, np.nan]), None, 0.0) is None  # NaN: missing
    for q in ([1e300, 0.0], [np.inf, 0.0], [0.0, -2000.0]):
        assert "outside the leader's range" in str(g.implausible(np.array(q), None, 0.0))
    ref = np.zeros(2)
    assert g.implausible(np.array([0.5, 0.0]), ref, 0.001) is None  # 10 * (1 + 50) ms
    assert "a step of 0.6 rad" in str(g.implausible(np.array([0.6, 0.0]), ref, 0.001))
    assert g.implausible(np.array([0.6, 0.0]), ref, 0.02) is None  # 10 rad/s * 70 ms
    so101 = armsync.load_scenario("so101-to-ur5").leader
    g = guard_for(so101)
    assert np.all(g.max_speed == 10.0) and g.upper[0] == pytest.approx(1.91986)
    assert g.implausible(np.full(5, 0.1), None, 0.0) is None
    assert "joint 0" in str(g.implausible(np.array([2.0, 0, 0, 0, 0]), None, 0.0))
    with pytest.raises(ValueError, match="max_speed"):
        Guard(2, max_speed=np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="seq_window"):
        Guard(2, seq_window=0)


def test_a_drain_reads_at_most_max_per_tick_and_counts_what_waits_or_overflows() -> None:
    with bind_receiver("127.0.0.1", 0) as rx, _pair() as tx:
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        inbox = Inbox(rx, 2, Guard(2, max_per_tick=64))
        for seq in range(200):
            tx.sendto(encode(seq, 0.0, _q(seq)), rx.getsockname())
        time.sleep(DELIVERY_S)
        got = [inbox.drain() for _ in range(4)]
        assert [g[0] for g in got if g is not None] == [63, 127, 191, 199]
        assert inbox.capped_ticks == 3 and inbox.received == 200 and inbox.read == 8
    with bind_receiver("127.0.0.1", 0) as rx, _pair() as tx:
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # the kernel's minimum
        inbox = Inbox(rx, 2)
        for seq in range(2000):
            tx.sendto(encode(seq, 0.0, np.zeros(2)), rx.getsockname())
        time.sleep(DELIVERY_S)
        while inbox.drain() is not None:
            pass
        # the kernel's count comes with the next datagram queued after the drops
        tx.sendto(encode(2000, 0.0, np.zeros(2)), rx.getsockname())
        time.sleep(DELIVERY_S)
        assert inbox.drain()[0] == 2000  # type: ignore[index]
        assert inbox.overflow > 0 and inbox.overflow + inbox.received == 2001, \
            (inbox.overflow, inbox.received)


def test_ports_outside_1_to_65535_are_refused() -> None:
    for port in (70000, -1):
        with pytest.raises(ValueError, match=r"port: must be a whole number in 0\.\.65535"):
            bind_receiver("127.0.0.1", port)
    with pytest.raises(ValueError, match=r"port: must be a whole number in 1\.\.65535"):
        stream_leader(("127.0.0.1", 70000), np.zeros((2, 2)), 1000.0)


# -- the command line ------------------------------------------------------------------

def _busy_port() -> tuple[socket.socket, int]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s, s.getsockname()[1]


#: (name, arguments, the option the message must name): ``{busy}`` is a port in use,
#: ``{txt}`` a file that is not .npy, ``{vec}`` a .npy of the wrong shape.
BAD_OPTIONS = [
    ("no sender", ["--port", "0", "--wait", "0.3", "--backend", "numpy", "--scenario",
                   "paper-mujoco"], "--wait"),
    ("port -1", ["--port", "-1"], "--port"),
    ("port 70000", ["--port", "70000"], "--port"),
    ("sender port 0", ["--role", "sender", "--port", "0"], "--port"),
    ("duration 0", ["--duration", "0"], "--duration"),
    ("duration nan", ["--duration", "nan"], "--duration"),
    ("rate 0", ["--rate", "0"], "--rate"),
    ("rate inf", ["--role", "sender", "--rate", "inf"], "--rate"),
    ("wait -1", ["--wait", "-1"], "--wait"),
    ("unknown scenario", ["--scenario", "no-such-scenario"], "--scenario"),
    ("port in use", ["--port", "{busy}", "--backend", "numpy"], "--port"),
    ("missing samples", ["--role", "sender", "--samples", "missing.npy"], "--samples"),
    ("samples not npy", ["--role", "sender", "--samples", "{txt}"], "--samples"),
    ("samples of a bad shape", ["--role", "sender", "--samples", "{vec}"], "--samples"),
    ("recording rate, no recording", ["--role", "sender", "--recording-rate"],
     "--recording-rate"),
    ("host does not resolve", ["--role", "sender", "--host", "no.such.host.invalid"],
     "--host"),
    ("bad peer", ["--peer", "127.0.0.1:99999"], "--peer"),
    ("missing key file", ["--key-file", "missing.key"], "--key-file"),
    ("seq window 0", ["--seq-window", "0"], "--seq-window"),
    ("max per tick 0", ["--max-per-tick", "0"], "--max-per-tick"),
    ("max speed nan", ["--max-speed", "nan"], "--max-speed"),
]


@pytest.mark.parametrize(("args", "option"), [c[1:] for c in BAD_OPTIONS],
                         ids=[c[0] for c in BAD_OPTIONS])
def test_every_bad_option_is_one_line_and_status_2(args: list[str], option: str,
                                                   tmp_path: Path) -> None:
    (tmp_path / "q.txt").write_text("not an array\n")
    np.save(tmp_path / "vec.npy", np.zeros(3))
    busy, port = _busy_port()
    with busy:
        argv = [a.format(busy=port, txt=tmp_path / "q.txt", vec=tmp_path / "vec.npy")
                for a in args]
        p = subprocess.run([sys.executable, "-m", "armsync.live.udp", *argv], cwd=tmp_path,
                           capture_output=True, text=True, timeout=60)
    err = p.stderr.strip()
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and err.count("\n") == 0, p.stderr
    assert err.startswith("python -m armsync.live.udp: error: ") and option in err, err
