"""Ordered parallel map over a process pool, with a per-item completion callback."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


def map_ordered(fn: Callable[[T], R], items: Sequence[T], workers: int = 1,
                on_done: Callable[[], None] | None = None) -> list[R]:
    """``[fn(x) for x in items]``, on ``workers`` processes when ``workers > 1``.

    The result order is that of ``items`` whatever the number of workers; ``on_done()``
    is called once per finished item (for a progress bar).
    """
    out: list[R] = []
    if workers <= 1:
        for item in items:
            out.append(fn(item))
            if on_done is not None:
                on_done()
        return out
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for result in pool.map(fn, items):
            out.append(result)
            if on_done is not None:
                on_done()
    return out
