"""Progress bars for the command line (tqdm on stderr, shown only after one second)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm

#: Seconds a task must run before its bar appears: short commands stay silent.
DELAY_S = 1.0


@contextmanager
def count_bar(total: int, desc: str, unit: str, quiet: bool) -> Iterator[Callable[[], None]]:
    """A bar over ``total`` items; yields ``done()`` to call once per finished item."""
    bar = tqdm(total=total, desc=desc, unit=unit, delay=DELAY_S, disable=quiet,
               file=sys.stderr, dynamic_ncols=True, leave=False)
    try:
        yield lambda: bar.update(1)
    finally:
        bar.close()


@contextmanager
def time_bar(t_end: float, desc: str, quiet: bool) -> Iterator[Callable[[float], None]]:
    """A bar over simulated time ``[0, t_end]``; yields ``progress(t)``."""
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
