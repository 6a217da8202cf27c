"""The ``armsync`` command's entry point: nothing heavy is imported before it runs.

Importing the command line (numpy, scipy, matplotlib, numba) takes about a second. A
Ctrl-C then would end in a ``KeyboardInterrupt`` traceback, or worse be lost: raised in a
callback of the import machinery, Python prints it as "Exception ignored" and goes on.
So during the imports Ctrl-C and SIGTERM end the process at once, with one line and exit
status 130 (nothing has been written yet); then the usual handling takes over
(:func:`armsync.cli.main`: the command stops cleanly, keeping what it wrote).
"""

import os
import signal
import sys
from types import FrameType

#: Exit status after Ctrl-C or SIGTERM: 128 + SIGINT, as shells report a Ctrl-C (the
#: command line's ``EXIT_INTERRUPTED``; this module imports none of it, on purpose).
EXIT_INTERRUPTED = 128 + signal.SIGINT


def _leave(signum: int, frame: FrameType | None) -> None:
    word = "terminated" if signum == signal.SIGTERM else "interrupted"
    os.write(2, f"armsync: {word} while starting; nothing was written\n".encode())
    os._exit(EXIT_INTERRUPTED)


def main() -> int:
    """Import and run :func:`armsync.cli.main`; Ctrl-C at any point exits 130, one line."""
    before = {s: signal.signal(s, _leave) for s in (signal.SIGINT, signal.SIGTERM)
              if signal.getsignal(s) is not signal.SIG_IGN}  # nohup, a background job
    try:
        from armsync.cli import main as cli_main
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
    try:
        return cli_main()
    except KeyboardInterrupt:  # between the imports and the command's own handling
        print("armsync: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
