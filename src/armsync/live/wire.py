"""The datagram of one leader sample, and the receiving end that keeps the newest.

One datagram per leader sample, little endian, ``12 + 8 n`` bytes for ``n`` leader
joints::

    uint32   seq      sequence number, +1 per sample (modulo 2**32)
    float64  stamp    the sender's time.monotonic() when it sent the sample [s]
    float64  q_m[n]   the leader's measured joint positions [rad]

:func:`encode` and :func:`decode` write and read it; :class:`Inbox` drains a
non-blocking socket of them (used by :mod:`armsync.live.udp`).

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import math
import select
import socket
import struct
import time

import numpy as np

from armsync.models.base import Array

#: ``seq`` and ``stamp``, the head of every datagram.
HEADER = struct.Struct("<Id")
#: Sequence numbers are counted modulo this (uint32).
SEQ_MOD = 2**32
#: Largest datagram read [bytes] (a longer one is truncated, then rejected by its length).
MAX_DATAGRAM = 65536

Sample = tuple[int, float, Array]  # (seq, stamp, q_m) of one decoded datagram


def encode(seq: int, stamp: float, q_m: Array) -> bytes:
    """One datagram: ``seq`` (modulo 2**32), ``stamp`` [s] and the joint positions ``q_m``.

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
    return HEADER.pack(int(seq) % SEQ_MOD, float(stamp)) + q.tobytes()


def decode(data: bytes, n: int | None = None) -> Sample:
    """``(seq, stamp, q_m)`` of one datagram; ``n`` is the expected number of joints.

    The positions are the sent float64 values bit for bit (NaN included: a missing
    measurement is the controller's to handle).

    Raises
    ------
    ValueError
        The length is not ``12 + 8 n`` bytes (for the given ``n``, or for any ``n >= 1``),
        or the stamp is not finite.
    """
    size = len(data) - HEADER.size
    if n is not None and size != 8 * n:
        raise ValueError(f"datagram of {len(data)} bytes: expected {HEADER.size + 8 * n} "
                         f"({HEADER.size} + 8 x {n} joints)")
    if size <= 0 or size % 8:
        raise ValueError(f"datagram of {len(data)} bytes: expected {HEADER.size} + 8 n bytes")
    seq, stamp = HEADER.unpack_from(data)
    if not math.isfinite(stamp):
        raise ValueError(f"datagram {seq}: the stamp is not finite ({stamp!r})")
    return seq, stamp, np.frombuffer(data, "<f8", offset=HEADER.size).astype(float)


def newer(seq: int, than: int) -> bool:
    """Whether ``seq`` comes after ``than`` (serial-number order: wraps at 2**32)."""
    return 0 < (seq - than) % SEQ_MOD < SEQ_MOD // 2


class Inbox:
    """The receiving end: drains the socket and keeps the newest sample by sequence number.

    Counters: ``received`` (valid datagrams), ``superseded`` (a newer one came in the
    same drain), ``out_of_order`` (not newer than the last sample returned), ``bad``
    (rejected by :func:`decode`) and ``span`` (sequence numbers from the first sample
    returned to the newest, both included).
    """

    def __init__(self, sock: socket.socket, n: int) -> None:
        sock.setblocking(False)
        self.sock, self.n = sock, n
        self.last_seq: int | None = None
        self.received = self.superseded = self.out_of_order = self.bad = self.span = 0

    def drain(self) -> Sample | None:
        """The newest sample that arrived since the last call, or ``None``."""
        best: Sample | None = None
        while True:
            try:
                data = self.sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            try:
                sample = decode(data, self.n)
            except ValueError:
                self.bad += 1  # counted and dropped: a bad datagram never stops the loop
                continue
            self.received += 1
            if self.last_seq is not None and not newer(sample[0], self.last_seq):
                self.out_of_order += 1
            elif best is not None and not newer(sample[0], best[0]):
                self.superseded += 1
            else:
                self.superseded += best is not None
                best = sample
        if best is not None:
            self.span += 1 if self.last_seq is None else (best[0] - self.last_seq) % SEQ_MOD
            self.last_seq = best[0]
        return best

    def wait(self, timeout_s: float) -> Sample:
        """Block until the first valid sample (raises ``TimeoutError`` after ``timeout_s``)."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0.0:
            select.select([self.sock], [], [], left)
            sample = self.drain()
            if sample is not None:
                return sample
        raise TimeoutError(f"no valid leader datagram on {self.sock.getsockname()} within "
                           f"{timeout_s} s ({self.bad} rejected)")
