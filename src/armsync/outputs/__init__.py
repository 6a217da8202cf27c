"""What a finished run becomes for people: its directory, figures, animation, 3-D viewer.

:mod:`armsync.outputs.run_dir` writes a run's directory (:func:`save_result`),
:mod:`armsync.outputs.plots` the figures, :mod:`armsync.outputs.animate` the animation,
:mod:`armsync.outputs.view` the rerun recording.

``armsync.outputs`` was one module before the layout of folders: its names stay
importable from here for one release, resolved when first used (PEP 562), so that
importing this package loads no figure code.
"""

from typing import Any

#: The names of the former ``armsync.outputs`` module, and where they live now.
MOVED_NAMES = {"save_result": "armsync.outputs.run_dir",
               **{name: "armsync.results.timeseries" for name in (
                   "TIMESERIES_FILES", "TIMESERIES_FORMATS", "timeseries_columns",
                   "timeseries_csv", "timeseries_file", "read_timeseries",
                   "write_timeseries")}}


def __getattr__(name: str) -> Any:
    if name not in MOVED_NAMES:
        raise AttributeError(f"module 'armsync.outputs' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(MOVED_NAMES[name]), name)
