"""The datagram of one leader sample, and the receiving end that keeps the newest.

One datagram per leader sample, little endian, ``12 + 8 n`` bytes for ``n`` leader
joints::

    uint32   seq      sequence number, +1 per sample (modulo 2**32)
    float64  stamp    the sender's time.monotonic() when it sent the sample [s]
    float64  q_m[n]   the leader's measured joint positions [rad]
    byte     mac[32]  only with a shared key: HMAC-SHA256 of all the bytes before it

:func:`encode` and :func:`decode` write and read it; :class:`Inbox` drains a
non-blocking socket of them under the peer rule of :mod:`armsync.live.guard` (used by
:mod:`armsync.live.udp`). Without a key the format is that of issue 15, byte for byte.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import select
import socket
import struct
import sys
import time

import numpy as np

from armsync.live.guard import Guard, Peer, same_peer
from armsync.models.base import Array

#: ``seq`` and ``stamp``, the head of every datagram.
HEADER = struct.Struct("<Id")
#: Sequence numbers are counted modulo this (uint32).
SEQ_MOD = 2**32
#: Largest datagram read [bytes] (a longer one is truncated, then rejected by its length).
MAX_DATAGRAM = 65536
#: Bytes of the HMAC-SHA256 trailer of a datagram sent with a shared key.
MAC_SIZE = hashlib.sha256().digest_size
#: ``SO_RXQ_OVFL`` (Linux): each read then carries the count of datagrams the kernel
#: dropped for a full buffer (not in Python's socket module).
SO_RXQ_OVFL = 40

Sample = tuple[int, float, Array]  # (seq, stamp, q_m) of one decoded datagram


class BadKey(ValueError):
    """A datagram whose HMAC trailer is missing or does not match the shared key."""


def mac(key: bytes, body: bytes) -> bytes:
    """The trailer of ``body``: HMAC-SHA256 with ``key``."""
    return hmac.new(key, body, hashlib.sha256).digest()


def encode(seq: int, stamp: float, q_m: Array, key: bytes | None = None) -> bytes:
    """One datagram: ``seq`` (modulo 2**32), ``stamp`` [s] and the joint positions ``q_m``.

    With ``key``, the :func:`mac` of those bytes follows them.

    Raises
    ------
    ValueError
        ``stamp`` not finite, or ``q_m`` not a non-empty vector of numbers.
    """
    if not math.isfinite(stamp):
        raise ValueError(f"stamp: must be finite, got {stamp!r}")
    q = np.asarray(q_m, dtype="<f8")
    if q.ndim != 1 or q.size == 0:
        raise ValueError(f"q_m: expected a vector of joint positions, got shape {q.shape}")
    body = HEADER.pack(int(seq) % SEQ_MOD, float(stamp)) + q.tobytes()
    return body if key is None else body + mac(key, body)


def decode(data: bytes, n: int | None = None, key: bytes | None = None) -> Sample:
    """``(seq, stamp, q_m)`` of one datagram; ``n`` is the expected number of joints.

    The positions are the sent float64 values bit for bit (NaN included: a missing
    measurement is the controller's to handle). With ``key``, the datagram has
    :data:`MAC_SIZE` more bytes, its :func:`mac`, checked first.

    Raises
    ------
    BadKey
        With ``key``: too short for a trailer, or the trailer does not match.
    ValueError
        The length is not ``12 + 8 n`` bytes (for the given ``n``, or for any ``n >= 1``;
        plus the trailer with ``key``), or the stamp is not finite.
    """
    tail = 0
    if key is not None:
        if len(data) < MAC_SIZE or not hmac.compare_digest(
                data[-MAC_SIZE:], mac(key, data[:-MAC_SIZE])):
            raise BadKey(f"datagram of {len(data)} bytes: no valid HMAC-SHA256 trailer "
                         "for the shared key")
        data, tail = data[:-MAC_SIZE], MAC_SIZE
    size = len(data) - HEADER.size
    if n is not None and size != 8 * n:
        mac_part = f" + {MAC_SIZE} HMAC" if tail else ""
        raise ValueError(f"datagram of {len(data) + tail} bytes: expected "
                         f"{HEADER.size + 8 * n + tail} ({HEADER.size} + 8 x {n} joints"
                         f"{mac_part})")
    if size <= 0 or size % 8:
        raise ValueError(f"datagram of {len(data)} bytes: expected {HEADER.size} + 8 n bytes")
    seq, stamp = HEADER.unpack_from(data)
    if not math.isfinite(stamp):
        raise ValueError(f"datagram {seq}: the stamp is not finite ({stamp!r})")
    return seq, stamp, np.frombuffer(data, "<f8", offset=HEADER.size).astype(float)


def newer(seq: int, than: int) -> bool:
    """Whether ``seq`` comes after ``than`` (serial-number order: wraps at 2**32)."""
    return 0 < (seq - than) % SEQ_MOD < SEQ_MOD // 2


def ahead(seq: int, of: int) -> int:
    """How many sequence numbers ``seq`` is ahead of ``of`` (modulo 2**32: 0 .. 2**32 - 1)."""
    return (seq - of) % SEQ_MOD


#: The counters of an :class:`Inbox`, by name (all start at 0).
COUNTERS = ("received", "superseded", "out_of_order", "bad", "span", "foreign", "bad_key",
            "out_of_window", "implausible", "capped_ticks", "overflow")


class Inbox:
    """The receiving end: drains the socket and keeps the newest acceptable sample.

    ``guard`` (:class:`~armsync.live.guard.Guard`; default: the rule with no limits for
    ``n`` joints) decides what is accepted. Counters (:data:`COUNTERS`): ``received``
    (valid datagrams of the peer's stream: in the window, or older), ``superseded`` (a
    newer one came in the same drain), ``out_of_order`` (not newer than the last sample
    returned), ``implausible`` (positions refused by the guard), ``bad`` (rejected by
    :func:`decode`), ``bad_key`` (its HMAC trailer wrong), ``foreign`` (not from the
    peer), ``out_of_window`` (more than ``guard.seq_window`` ahead), ``capped_ticks``
    (drains stopped by ``guard.max_per_tick`` with datagrams waiting), ``overflow``
    (dropped by the kernel, the socket's buffer full; Linux) and ``span`` (sequence
    numbers from the first sample returned to the newest, both included). ``peer`` is the
    address datagrams are taken from (``guard.peer``, else the sender of the first
    accepted one); ``read`` the datagrams read by the last drain.
    """

    def __init__(self, sock: socket.socket, n: int, guard: Guard | None = None) -> None:
        sock.setblocking(False)
        self.sock, self.n = sock, n
        self.guard = Guard(n) if guard is None else guard
        if self.guard.n != n:
            raise ValueError(f"guard: for {self.guard.n} joints, the datagrams carry {n}")
        self.peer: Peer | None = self.guard.peer
        self.last_seq: int | None = None
        self.ref: Array | None = None  # the last accepted sample with all joints finite
        self.ref_time = math.nan  # when it was accepted (time.monotonic())
        self.read = 0
        self.received = self.superseded = self.out_of_order = self.bad = self.span = 0
        self.foreign = self.bad_key = self.out_of_window = self.implausible = 0
        self.capped_ticks = self.overflow = 0
        self.ancillary = 0
        if sys.platform.startswith("linux"):
            try:
                sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
                self.ancillary = socket.CMSG_SPACE(4)
            except OSError:  # not supported here: overflow stays 0
                pass

    def counters(self) -> dict[str, int]:
        """The counters (:data:`COUNTERS`) by name."""
        return {name: int(getattr(self, name)) for name in COUNTERS}

    def _receive(self) -> tuple[bytes, object]:
        """One datagram and its sender (``BlockingIOError`` when none waits)."""
        if not self.ancillary:
            return self.sock.recvfrom(MAX_DATAGRAM)
        data, anc, _, addr = self.sock.recvmsg(MAX_DATAGRAM, self.ancillary)
        for level, kind, value in anc:
            if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(value) >= 4:
                self.overflow = max(self.overflow, int.from_bytes(value[:4], sys.byteorder))
        return data, addr

    def drain(self) -> Sample | None:
        """The newest acceptable sample that arrived since the last call, or ``None``.

        Reads at most ``guard.max_per_tick`` datagrams (the rest wait for the next call).
        Each is checked in this order: the peer, the key and the length (:func:`decode`),
        the order and window of its sequence number, then (if it would be the newest) the
        plausibility of its positions (:meth:`~armsync.live.guard.Guard.implausible`).
        """
        g = self.guard
        best: Sample | None = None
        now = time.monotonic()
        self.read = 0
        while True:
            if self.read == g.max_per_tick:
                readable, _, _ = select.select([self.sock], [], [], 0.0)
                self.capped_ticks += bool(readable)
                break
            try:
                data, addr = self._receive()
            except (BlockingIOError, InterruptedError):
                break
            self.read += 1
            if not same_peer(self.peer, addr):
                self.foreign += 1  # counted and dropped before anything else is read
                continue
            try:
                sample = decode(data, self.n, g.key)
            except BadKey:
                self.bad_key += 1
                continue
            except ValueError:
                self.bad += 1  # counted and dropped: a bad datagram never stops the loop
                continue
            seq = sample[0]
            newest = best[0] if best is not None else self.last_seq
            if newest is not None and 0 < ahead(seq, newest) < SEQ_MOD // 2 \
                    and ahead(seq, newest) > g.seq_window:
                self.out_of_window += 1  # a far jump: not part of the stream
                continue
            self.received += 1
            if self.last_seq is not None and not newer(seq, self.last_seq):
                self.out_of_order += 1
            elif best is not None and not newer(seq, best[0]):
                self.superseded += 1
            elif g.implausible(sample[2], self.ref, now - self.ref_time) is not None:
                self.implausible += 1
            else:
                self.superseded += best is not None
                best = sample
                if self.peer is None:  # the first accepted datagram's sender is the peer
                    self.peer = (addr[0], addr[1])  # type: ignore[index]
        if best is not None:
            self.span += 1 if self.last_seq is None else ahead(best[0], self.last_seq)
            self.last_seq = best[0]
            if np.all(np.isfinite(best[2])):
                self.ref, self.ref_time = best[2], now
        return best

    def wait(self, timeout_s: float) -> Sample:
        """Block until the first valid sample (raises ``TimeoutError`` after ``timeout_s``)."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0.0:
            select.select([self.sock], [], [], left)
            sample = self.drain()
            if sample is not None:
                return sample
        dropped = {k: v for k, v in self.counters().items() if v and k != "span"}
        raise TimeoutError(f"no valid leader datagram on {self.sock.getsockname()} within "
                           f"{timeout_s} s (dropped: {dropped or 'none'})")
