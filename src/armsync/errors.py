"""The exception types a command reports without a traceback.

:class:`InputError` is bad input (exit status 2); :class:`Stopped` a command stopped by
its environment (exit status 3), :class:`NoSpace` among them. Anything else that goes
wrong is a bug, and the command line says so with a traceback (exit status 1) instead of
passing it off as the user's mistake.
"""

from __future__ import annotations

import errno

#: The ``errno`` values of a write that found no room: a full disk, a full quota, a file
#: past the size limit (``RLIMIT_FSIZE``; Python ignores ``SIGXFSZ``, so the write fails).
NO_SPACE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


class InputError(ValueError):
    """Invalid input (scenario, sweep file, option, directory); the message names the field."""


class Stopped(RuntimeError):
    """A command stopped by its environment (a killed worker process, a full disk).

    Neither the input nor a bug: the command line reports it with exit status 3, and what
    was done is kept.
    """


class NoSpace(Stopped):
    """An output file could not be written for lack of room (:data:`NO_SPACE_ERRNOS`).

    The message names the file; the files written before it are kept.
    """


def no_space(exc: BaseException) -> bool:
    """Whether ``exc`` is an ``OSError`` of a write that found no room."""
    return isinstance(exc, OSError) and exc.errno in NO_SPACE_ERRNOS


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run; what was recorded up to there comes along.

    ``cause`` is the interrupt itself (``KeyboardInterrupt``, or the command line's SIGTERM
    exception); an engine sets ``filled``, the samples it recorded, and
    :func:`armsync.engines.simulator.simulate` sets ``result``, the run up to there (status
    ``"interrupted"``).
    """

    def __init__(self, cause: BaseException, filled: int = 0, result: object = None) -> None:
        super().__init__(str(cause))
        self.cause, self.filled, self.result = cause, filled, result
