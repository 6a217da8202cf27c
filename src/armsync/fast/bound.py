"""The compiled entry point of a numba dispatcher for fixed argument types."""

from __future__ import annotations

from typing import Any


def bound_entry(dispatcher: Any, *args: Any) -> Any:
    """The compiled entry point of ``dispatcher`` for these arguments, without dispatch.

    Calling ``dispatcher(*args)`` types every argument at every call (several
    microseconds for a random generator); a loop that passes the same objects each time
    calls the entry point of their signature directly. The arguments' types must not
    change between calls.
    """
    from numba import typeof

    sig = tuple(typeof(a) for a in args)
    if sig not in dispatcher.overloads:
        dispatcher.compile(sig)
    return dispatcher.overloads[sig].entry_point
