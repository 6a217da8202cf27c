"""Progress on stderr: a tqdm bar on a terminal, a few plain lines in a log.

Both appear only once a task has run for :data:`DELAY_S`, so short commands stay silent.
Where stderr is not a terminal (redirected to a file or a pipe) a bar would leave its
carriage-return redraws in the log, ending in a frozen line; there a plain line is
printed each time another :data:`LOG_STEP_PERCENT` of the task is done, at most ten.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm

#: Seconds a task must run before its bar (or its first line) appears.
DELAY_S = 1.0
#: Percent of a task between two plain progress lines.
LOG_STEP_PERCENT = 10


def notice(quiet: bool) -> Callable[[str], None]:
    """``say(text)``: one line on stderr at once, or nothing when ``quiet``."""
    def say(text: str) -> None:
        if not quiet:
            print(text, file=sys.stderr, flush=True)
    return say


def stderr_is_terminal() -> bool:
    """Whether stderr is an interactive terminal (not a file, a pipe or closed)."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced by an object without it, or closed
        return False


class LogLines:
    """Plain progress lines: ``desc: 40% (detail, 12 s)`` at each :data:`LOG_STEP_PERCENT`.

    ``detail(n, total)`` says how far, in the task's units. Nothing is printed before
    :data:`DELAY_S` has passed; a step passed earlier is not printed late.
    """

    def __init__(self, total: float, desc: str, detail: Callable[[float, float], str]) -> None:
        self.total, self.desc, self.detail = total, desc, detail
        self.n, self.last = 0.0, 0
        self.start = time.monotonic()

    def update(self, n: float) -> None:
        """The task has reached ``n`` of ``total``."""
        self.n = n
        pct = int(100 * n / self.total) if self.total > 0 else 100
        pct -= pct % LOG_STEP_PERCENT
        if pct <= self.last:
            return
        self.last = pct
        elapsed = time.monotonic() - self.start
        if elapsed >= DELAY_S:
            print(f"{self.desc}: {pct:3d}% ({self.detail(n, self.total)}, {elapsed:.0f} s)",
                  file=sys.stderr, flush=True)


@contextmanager
def count_bar(total: int, desc: str, unit: str, quiet: bool, initial: int = 0
              ) -> Iterator[Callable[..., None]]:
    """A bar over ``total`` items, ``initial`` of them done already.

    Yields ``done(**postfix)`` to call once per finished item; ``postfix`` (such as
    ``failed=2``) is shown beside the bar on a terminal.
    """
    if not quiet and not stderr_is_terminal():
        lines = LogLines(total, desc, lambda n, tot: f"{n:.0f}/{tot:.0f} {unit}")
        lines.update(initial)  # silent: a resumed task's start is not a step
        yield lambda **_: lines.update(lines.n + 1)
        return
    bar = tqdm(total=total, initial=initial, desc=desc, unit=unit, delay=DELAY_S,
               disable=quiet, file=sys.stderr, dynamic_ncols=True, leave=False)

    def done(**postfix: object) -> None:
        if postfix:
            bar.set_postfix(postfix, refresh=False)
        bar.update(1)
    try:
        yield done
    finally:
        bar.close()


@contextmanager
def time_bar(t_end: float, desc: str, quiet: bool) -> Iterator[Callable[[float], None]]:
    """A bar over simulated time ``[0, t_end]``; yields ``progress(t)``."""
    if not quiet and not stderr_is_terminal():
        lines = LogLines(t_end, desc, lambda n, tot: f"t = {n:.2f}/{tot:.2f} s simulated")
        yield lambda t: lines.update(min(max(t, lines.n), t_end))
        return
    bar = tqdm(total=t_end, desc=desc, unit="s", delay=DELAY_S, disable=quiet,
               file=sys.stderr, dynamic_ncols=True, leave=False,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| t = {n:.2f}/{total:.2f} s "
                          "simulated [{elapsed}<{remaining}]")

    def progress(t: float) -> None:
        if bar.n == 0 and t > 0:  # the first step done: restart the clock, so that the
            bar.reset(total=t_end)  # rate (and remaining time) leaves out the kernel load
        t = min(max(t, bar.n), t_end)
        bar.update(t - bar.n)

    try:
        yield progress
    finally:
        bar.close()


#: ``progress(t)`` is told the simulated time reached [s], at most ~200 times a run.
Progress = Callable[[float], None]


class Ticker:
    """Calls ``progress(t)`` when ``t`` has advanced by 0.5 % of ``t_end`` (or at the end)."""

    def __init__(self, progress: Progress | None, t_end: float) -> None:
        self.progress, self.step, self.next = progress, 0.005 * t_end, 0.0

    def __call__(self, t: float) -> None:
        """Report ``t`` if it is far enough past the last report."""
        if self.progress is not None and t >= self.next:
            self.next = t + self.step
            self.progress(t)
