"""The ``armsync`` command line: the parser, one module per command family, their runs.

:func:`main` (:mod:`armsync.cli.commands`) parses and dispatches; :mod:`armsync.entry` is
the console script's entry point, which imports this package only after installing its
signal handlers.
"""

from armsync.cli.commands import main

__all__ = ["main"]
