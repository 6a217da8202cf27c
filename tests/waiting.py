"""Waiting in the tests for an event (a line printed, a file written, a process gone).

Never for a time: how long a step takes depends on the machine's load. The timeouts are
a safety net only; when one runs out, the failure says what did not happen.
"""

from __future__ import annotations

import re
import subprocess
import threading
import time
from collections.abc import Callable
from typing import IO, Any, TypeVar

T = TypeVar("T")

#: The safety net: an event that has not come in this long is not coming [s].
TIMEOUT_S = 300.0
#: How often :func:`wait_until` looks [s]: how soon an event is seen, nothing more.
POLL_S = 0.02


def wait_until(condition: Callable[[], T], what: str, *, timeout_s: float = TIMEOUT_S,
               proc: subprocess.Popen[Any] | None = None) -> T:
    """The first true value of ``condition()``, asked every :data:`POLL_S`.

    Fails, naming ``what`` (the event awaited), after ``timeout_s``, or with ``proc`` as
    soon as that process has ended without the event.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        ended = proc is not None and proc.poll() is not None
        value = condition()
        if value:
            return value
        if ended:
            assert proc is not None
            raise AssertionError(f"awaited {what}: the process ended first "
                                 f"(status {proc.returncode})")
        if time.monotonic() > deadline:
            raise AssertionError(f"awaited {what}: not within {timeout_s:g} s")
        time.sleep(POLL_S)


class Lines:
    """The lines of a child process's text stream, read by a thread as they come."""

    def __init__(self, stream: IO[str]) -> None:
        self.lines: list[str] = []
        self.ended = False
        self.changed = threading.Condition()
        self.reader = threading.Thread(target=self.read, args=(stream,), daemon=True)
        self.reader.start()

    def read(self, stream: IO[str]) -> None:
        """Collect ``stream``'s lines until it ends (the reader thread)."""
        for line in stream:
            with self.changed:
                self.lines.append(line)
                self.changed.notify_all()
        with self.changed:
            self.ended = True
            self.changed.notify_all()

    def wait_for(self, pattern: str, what: str, timeout_s: float = TIMEOUT_S) -> re.Match[str]:
        """The match of the first line with ``pattern`` (``re.search``), once it is printed.

        Fails, naming ``what`` and quoting the lines so far, if the stream ends first
        or after ``timeout_s``.
        """
        regex, seen = re.compile(pattern), 0
        deadline = time.monotonic() + timeout_s
        with self.changed:
            while True:
                for line in self.lines[seen:]:
                    if (match := regex.search(line)) is not None:
                        return match
                seen = len(self.lines)
                left = deadline - time.monotonic()
                if self.ended or left <= 0:
                    why = "the stream ended first" if self.ended else \
                        f"not within {timeout_s:g} s"
                    raise AssertionError(f"awaited {what} ({pattern!r}): {why}; it printed:\n"
                                         + "".join(self.lines))
                self.changed.wait(left)

    def text(self, timeout_s: float = TIMEOUT_S) -> str:
        """Everything the stream carried, once it has ended (its process closed it)."""
        self.reader.join(timeout_s)
        if self.reader.is_alive():
            raise AssertionError(f"awaited the end of the stream: not within {timeout_s:g} s")
        return "".join(self.lines)
