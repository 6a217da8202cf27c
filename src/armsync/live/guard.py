"""The UDP peer rule: which datagrams may move the follower (issue 29).

A receiver takes datagrams from one peer only, within a forward window of sequence
numbers, with plausible joint positions, and reads at most a fixed number of datagrams
per tick. :class:`Guard` holds the rule; :class:`armsync.live.wire.Inbox` applies it and
counts every datagram it drops, by reason:

- ``foreign``: from another address than the peer (``--peer HOST[:PORT]``, or the
  sender of the first accepted datagram);
- ``bad_key``: with a shared key (:func:`read_key`), a datagram whose HMAC-SHA256
  trailer is missing or wrong;
- ``out_of_window``: a sequence number more than ``seq_window`` ahead of the newest
  (a wrap modulo 2**32 is one step like any other);
- ``implausible``: a position not finite (NaN passes: a missing measurement, the
  controller's to count), beyond the leader's joint limits (+ ``limit_margin``), beyond
  ``MAX_ABS_RAD`` for a joint without limits, or farther from the last accepted sample
  than ``max_speed * (elapsed + step_slack_s)``;
- ``capped_ticks``: ticks at which ``max_per_tick`` datagrams were read and more were
  waiting (they stay in the socket for the next tick), and ``overflow``, datagrams the
  kernel dropped because the socket's buffer was full (Linux ``SO_RXQ_OVFL``).

A dropped datagram never reaches the controller: a tick without an accepted sample
calls it with ``q_m = None``, so a stream that is only foreign or implausible ends in
the watchdog's safe mode.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import math
import os
import socket
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from armsync.config.leader import MAX_SPEED, joint_limits, velocity_limits
from armsync.models.base import Array

#: Sequence numbers accepted ahead of the newest: 4096 samples, 4 s at 1 kHz (a longer
#: gap trips the watchdog long before).
SEQ_WINDOW = 4096
#: Datagrams read per tick at most: a 1 kHz leader brings 1-2, about 10 after a 10 ms
#: stall of the loop. Each costs about 5-17 us (the peer's: decoded and checked; on the
#: loaded 2-core machine), so 32 bound a tick's reading to about 0.2-0.5 ms.
MAX_PER_TICK = 32
#: Slack of the step bound [s]: the arrival time is known to a tick, samples come in
#: bursts, and a recording held at 1 kHz jumps once per recorded frame (33 ms at 30 fps).
STEP_SLACK_S = 0.05
#: Joint positions beyond the limits accepted [rad] (the recorded leader's default
#: ``joint_limit_tolerance``).
LIMIT_MARGIN = 0.02
#: Largest |q| [rad] of a joint without limits (about 160 turns).
MAX_ABS_RAD = 1000.0
#: Environment variable holding the shared key (instead of a file).
KEY_ENV = "ARMSYNC_UDP_KEY"

Peer = tuple[str, int | None]  # (IP address, port or None: any port of that host)


@dataclass(frozen=True, eq=False)
class Guard:
    """The receiver's rule (module docstring). ``lower``/``upper``/``max_speed`` per joint.

    Raises ``ValueError`` naming the field when a setting is out of range.
    """

    n: int
    peer: Peer | None = None
    key: bytes | None = None
    seq_window: int = SEQ_WINDOW
    max_per_tick: int = MAX_PER_TICK
    lower: Array = field(default_factory=lambda: np.empty(0))
    upper: Array = field(default_factory=lambda: np.empty(0))
    max_speed: Array = field(default_factory=lambda: np.empty(0))
    step_slack_s: float = STEP_SLACK_S
    limit_margin: float = LIMIT_MARGIN
    #: the range a position must lie in: the limits (+ margin), or +-MAX_ABS_RAD without
    lo: Array = field(init=False)
    hi: Array = field(init=False)

    def __post_init__(self) -> None:
        n = self.n
        if not 1 <= self.seq_window < 2**31:
            raise ValueError(f"seq_window: must be in 1..2**31 - 1, got {self.seq_window!r}")
        if self.max_per_tick < 1:
            raise ValueError(f"max_per_tick: must be >= 1, got {self.max_per_tick!r}")
        if self.key is not None and not self.key:
            raise ValueError("key: must not be empty")
        fill = {"lower": -np.inf, "upper": np.inf, "max_speed": MAX_SPEED}
        for name, default in fill.items():
            v = np.asarray(getattr(self, name), dtype=float)
            v = np.full(n, default) if v.size == 0 else np.broadcast_to(v, (n,)).copy()
            object.__setattr__(self, name, v)
        if not np.all(self.max_speed > 0) or np.any(np.isnan(self.max_speed)):
            raise ValueError(f"max_speed: must be > 0 [rad/s], got {self.max_speed.tolist()}")
        for name in ("step_slack_s", "limit_margin"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name}: must be a finite number >= 0")
        object.__setattr__(self, "lo", np.where(np.isfinite(self.lower),
                                                self.lower - self.limit_margin, -MAX_ABS_RAD))
        object.__setattr__(self, "hi", np.where(np.isfinite(self.upper),
                                                self.upper + self.limit_margin, MAX_ABS_RAD))

    def implausible(self, q: Array, ref: Array | None, elapsed_s: float) -> str | None:
        """Why ``q`` is implausible after ``ref`` accepted ``elapsed_s`` ago, or ``None``.

        NaN passes (a missing measurement); ``ref`` is the last accepted sample with all
        joints finite (``None``: none yet).
        """
        bad = np.isinf(q) | (q < self.lo) | (q > self.hi)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            return f"joint {j}: {q[j]!r} rad outside the leader's range"
        if ref is not None:
            bound = self.max_speed * (elapsed_s + self.step_slack_s)
            jump = np.abs(q - ref) > bound
            if jump.any():
                j = int(np.flatnonzero(jump)[0])
                return (f"joint {j}: a step of {abs(q[j] - ref[j]):.3g} rad in "
                        f"{elapsed_s:.3g} s (at most {bound[j]:.3g})")
        return None


def same_peer(peer: Peer | None, addr: Any) -> bool:
    """Whether ``addr`` (a ``recvfrom`` address) is ``peer`` (any address if ``None``)."""
    return peer is None or (addr[0] == peer[0] and peer[1] in (None, addr[1]))


def guard_for(leader: Any, **settings: Any) -> Guard:
    """The :class:`Guard` of a leader model: its joint limits and velocity limits.

    ``settings`` are the other fields (``peer``, ``key``, ...). A Pinocchio model's
    ``velocityLimit`` gives ``max_speed`` where it is finite and > 0 (else
    :data:`MAX_SPEED`); the limits come from :func:`armsync.config.leader.joint_limits`.
    """
    n = leader.n
    lo, hi = joint_limits(leader)
    speed = velocity_limits(leader)
    settings.setdefault("max_speed", speed)
    return Guard(n, lower=lo, upper=hi, **settings)


def parse_peer(text: str) -> Peer:
    """``HOST[:PORT]`` (``[V6]:PORT`` for IPv6) as ``(IP address, port or None)``.

    Raises
    ------
    ValueError
        An empty host, a port outside 1..65535, or a host that does not resolve.
    """
    host, port = text, None
    if text.startswith("["):
        host, _, rest = text[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else (None if not rest else "?")
    elif text.count(":") == 1:
        host, port = text.split(":")
    if not host:
        raise ValueError(f"peer {text!r}: expected HOST[:PORT]")
    number = None
    if port is not None:
        if not port.isdigit() or not 1 <= int(port) <= 65535:
            raise ValueError(f"peer {text!r}: the port must be a number in 1..65535")
        number = int(port)
    try:
        ip = socket.getaddrinfo(host, None, type=socket.SOCK_DGRAM)[0][4][0]
    except OSError as exc:
        raise ValueError(f"peer {text!r}: {host!r} does not resolve ({exc})") from exc
    return str(ip), number


def read_key(path: str | Path | None = None) -> bytes | None:
    """The shared key: the file ``path``, else :data:`KEY_ENV`, else ``None`` (no key).

    The file's bytes, or the variable's UTF-8, stripped of whitespace at both ends.

    Raises
    ------
    ValueError
        The file cannot be read, or the key is empty.
    """
    if path is not None:
        try:
            key = Path(path).read_bytes().strip()
        except OSError as exc:
            raise ValueError(f"key file {str(path)!r}: {exc.strerror or exc}") from exc
        if not key:
            raise ValueError(f"key file {str(path)!r}: is empty")
        return key
    text = os.environ.get(KEY_ENV)
    if text is None:
        return None
    if not text.strip():
        raise ValueError(f"{KEY_ENV}: is set but empty")
    return text.strip().encode()
