"""The options of ``python -m armsync.live.udp``: the parser, their checks, the sender's run.

:func:`check_options` refuses a bad option with an :class:`~armsync.errors.InputError`
naming it (the command prints it on one line and exits with status 2, issue 29), before
anything runs; :func:`scenario_option` and :func:`resolve_option` do the same for a
scenario and a host; :func:`send` is ``--role sender``.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from armsync.config.files import load_scenario
from armsync.config.scenario import Scenario
from armsync.errors import InputError
from armsync.live.guard import KEY_ENV, MAX_PER_TICK, MAX_SPEED, SEQ_WINDOW
from armsync.live.sender import check_port, leader_stream, stream_leader, udp_address
from armsync.models.base import Array

#: The command's one-line description.
DESCRIPTION = ("The leader's joint positions over UDP, and a fixed-rate loop of the "
               "controller fed by them.")

#: The command's name in its messages.
PROG = "python -m armsync.live.udp"


def parser() -> argparse.ArgumentParser:
    """The command's argument parser."""
    p = argparse.ArgumentParser(prog=PROG, description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=f"The shared key: --key-file, or the environment "
                                       f"variable {KEY_ENV} (never on the command line).")
    p.add_argument("--role", choices=("sender", "receiver"), default="receiver")
    p.add_argument("--demo", action="store_true",
                   help="run a sender subprocess and the receiver on 127.0.0.1")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=9870,
                   help="1..65535 (receiver: 0 = any free port; default 9870)")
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
    p.add_argument("--peer", metavar="HOST[:PORT]",
                   help="receiver: take datagrams from this sender only (default: the "
                        "sender of the first accepted datagram)")
    p.add_argument("--key-file", metavar="FILE",
                   help="both: a shared key; every datagram carries an HMAC-SHA256 of it")
    p.add_argument("--seq-window", type=int, default=SEQ_WINDOW,
                   help=f"receiver: sequence numbers accepted ahead of the newest "
                        f"(default {SEQ_WINDOW})")
    p.add_argument("--max-per-tick", type=int, default=MAX_PER_TICK,
                   help=f"receiver: datagrams read per tick at most (default {MAX_PER_TICK})")
    p.add_argument("--max-speed", type=float,
                   help="receiver: a leader joint's largest speed [rad/s] (default: the "
                        f"model's velocity limits, else {MAX_SPEED:g})")
    return p


def positive_option(value: float, option: str) -> None:
    """Refuse ``value`` unless it is a finite number > 0 (``InputError`` naming ``option``)."""
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{option}: must be a finite number > 0, got {value!r}")


def check_options(a: argparse.Namespace) -> None:
    """Refuse bad options (``InputError`` naming the option) before anything runs."""
    for value, option in ((a.rate, "--rate"), (a.duration, "--duration"),
                          (a.wait, "--wait")):
        positive_option(value, option)
    if a.max_speed is not None:
        positive_option(a.max_speed, "--max-speed")
    receiver = a.role == "receiver" or a.demo
    try:
        check_port(a.port, any_free=receiver)
    except ValueError as exc:
        raise InputError(f"--port: {str(exc).removeprefix('port: ')}") from None
    if not 1 <= a.seq_window < 2**31:
        raise InputError(f"--seq-window: must be in 1..{2**31 - 1}, got {a.seq_window}")
    if a.max_per_tick < 1:
        raise InputError(f"--max-per-tick: must be >= 1, got {a.max_per_tick}")
    if a.samples is not None and (a.role != "sender" or a.demo):
        raise InputError("--samples: only for --role sender")
    if a.samples is not None and a.recording_rate:
        raise InputError("--recording-rate: needs a scenario with a recorded leader, "
                         "not --samples")


def scenario_option(name: str) -> Scenario:
    """``--scenario``: the loaded scenario (its ``InputError`` naming the option)."""
    try:
        return load_scenario(name)
    except InputError as exc:
        raise InputError(f"--scenario: {exc}") from None


def resolve_option(host: str, port: int) -> None:
    """``--host``: refuse a host that does not resolve."""
    try:
        udp_address(host, port)
    except OSError as exc:
        raise InputError(f"--host {host!r}: does not resolve ({exc.strerror or exc})") from None


def send(a: argparse.Namespace, key: bytes | None) -> int:
    """``--role sender``: stream the leader (``--samples`` or the scenario); status 0."""
    resolve_option(a.host, a.port)
    leader: Scenario | Array
    if a.samples:
        try:
            leader = np.load(a.samples, allow_pickle=False)
        except (OSError, ValueError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise InputError(f"--samples {a.samples}: cannot read a .npy array "
                             f"({reason})") from None
        try:
            leader_stream(leader, a.rate, a.duration)
        except ValueError as exc:
            raise InputError(f"--samples {a.samples}: {exc}") from None
    else:
        leader = scenario_option(a.scenario)
        if a.recording_rate and leader.recording is None:
            raise InputError(f"--recording-rate: the scenario {a.scenario!r} has no "
                             "recorded leader")
    rate = None if a.recording_rate else a.rate
    sent = stream_leader((a.host, a.port), leader, rate, a.duration, key=key)
    how = "at the recording's stamps" if rate is None else f"at {rate:g} Hz"
    print(f"sent {sent} samples to {a.host}:{a.port} {how}")
    return 0
