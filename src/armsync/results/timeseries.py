"""A run's time series in its directory: ``timeseries.csv`` and ``timeseries.parquet``.

Written atomically (:mod:`armsync.atomic`), read back by :mod:`armsync.results.load`; the
columns carry their units (:mod:`armsync.results.units`).
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from armsync.atomic import write_text_atomic
from armsync.errors import InputError, NoSpace
from armsync.models.base import Array
from armsync.results.parquet import read_parquet, write_parquet
from armsync.results.result import Result
from armsync.results.units import TIME_UNIT, Column, columns, label, split_label

#: The time-series files of a run directory, in the order they are read (Parquet is exact).
TIMESERIES_FILES = ("timeseries.parquet", "timeseries.csv")
#: What ``save_result(..., timeseries=...)`` writes.
TIMESERIES_FORMATS = {"csv": ("csv",), "parquet": ("parquet",), "both": ("csv", "parquet")}


def _names(result: Result) -> list[str]:
    """SIGNALS first, then any extra signals of the run (measured values, commands)."""
    return result.names


def _columns(result: Result) -> list[Column]:
    """``t`` then ``<signal>_<component>`` (components from 1), with their units."""
    widths = [(name, result[name].shape[1]) for name in _names(result)]
    return [Column("t", "t", 1, TIME_UNIT), *columns(widths, result.scenario)]


def timeseries_columns(result: Result) -> list[str]:
    """CSV column names: ``t [s]`` then ``<signal>_<component> [unit]`` (from 1).

    A signal without a known unit (:func:`armsync.results.units.signal_unit`) has no bracket.
    """
    return [label(c.name, c.unit) for c in _columns(result)]


def _table(result: Result) -> Array:
    return np.column_stack([result.t] + [result[name] for name in _names(result)])


def timeseries_csv(result: Result) -> str:
    """The time series as CSV text, one row per controller sample."""
    buf = io.StringIO()
    np.savetxt(buf, _table(result), delimiter=",", header=",".join(timeseries_columns(result)),
               comments="", fmt="%.12g")
    return buf.getvalue()


def timeseries_file(directory: Path) -> Path | None:
    """The time-series file of a run directory (:data:`TIMESERIES_FILES`), None if none."""
    return next((directory / name for name in TIMESERIES_FILES
                 if (directory / name).is_file()), None)


def _read_csv(path: Path) -> tuple[list[str], Array]:
    try:
        with open(path, encoding="utf-8") as f:
            names = f.readline().strip().split(",")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (CSV)") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
        try:
            data: Array = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as exc:
            raise InputError(f"{path}: not a table of numbers ({exc})") from None
    return names, data


def read_timeseries(path: Path) -> tuple[Array, dict[str, Array]]:
    """Read ``timeseries.csv`` or ``timeseries.parquet``: the times and each signal.

    Parameters
    ----------
    path : Path
        A CSV file with a header row ``t [s],<signal>_1 [unit],...`` (components from 1;
        the ``[unit]`` is optional, so the headers of older runs read too) and one row per
        sample, as :func:`armsync.results.timeseries.timeseries_csv` writes it; or a Parquet file
        (suffix ``.parquet``) with the same columns.

    Returns
    -------
    t : ndarray, shape (N,)
        Sample times [s].
    signals : dict of str to ndarray, shape (N, k)
        The components of each signal, in the order of their numbers.

    Raises
    ------
    InputError
        If the header or the data are not of that form, or there are no samples.
    """
    raw, data = read_parquet(path) if path.suffix == ".parquet" else _read_csv(path)
    names = [split_label(name)[0] for name in raw]
    if not names or names[0] != "t":
        raise InputError(f"{path}: expected a header row starting with 't', got "
                         f"{raw[0] if raw else ''!r}")
    if data.shape[0] == 0:
        raise InputError(f"{path}: no samples")
    if data.shape[1] != len(names):
        raise InputError(f"{path}: {len(names)} column names but {data.shape[1]} columns")
    t = data[:, 0]
    bad = np.flatnonzero(~np.isfinite(t) | np.r_[False, np.diff(t) <= 0])
    if bad.size:  # a row is the line after the header: row 1 is the first sample
        raise InputError(f"{path}: row {bad[0] + 1}, column t: the times must be finite and "
                         f"increasing, got {t[bad[0]]!r}")
    groups: dict[str, list[tuple[int, int]]] = {}
    for col, name in enumerate(names[1:], start=1):
        base, _, k = name.rpartition("_")
        if base and k.isdigit():
            groups.setdefault(base, []).append((int(k), col))
    signals = {base: data[:, [col for _, col in sorted(cols)]] for base, cols in groups.items()}
    return data[:, 0].copy(), signals


def write_timeseries(result: Result, directory: Path, timeseries: str = "csv"
                     ) -> dict[str, Path]:
    """Write ``timeseries.csv`` and/or ``timeseries.parquet`` (:data:`TIMESERIES_FORMATS`).

    The Parquet file has the CSV's columns without the ``[unit]`` (float64, exact), the unit
    of each in its field metadata ``unit``. Returns ``{"timeseries": csv,
    "timeseries_parquet": parquet}`` for those written.
    """
    if timeseries not in TIMESERIES_FORMATS:
        raise InputError(f"timeseries: expected one of {', '.join(TIMESERIES_FORMATS)}, "
                         f"got {timeseries!r}")
    cols = _columns(result)
    writers = {
        "csv": lambda: {"timeseries": write_text_atomic(directory / "timeseries.csv",
                                                        timeseries_csv(result))},
        "parquet": lambda: {"timeseries_parquet": write_parquet(
            directory / "timeseries.parquet", [c.name for c in cols], _table(result),
            [c.unit for c in cols])},
    }
    return write_each([writers[fmt] for fmt in TIMESERIES_FORMATS[timeseries]])


def write_each(writers: list[Callable[[], dict[str, Path]]]) -> dict[str, Path]:
    """The paths each writer returns; on a full disk the next ones are still tried.

    So that the files that fit are kept; then the first :class:`~armsync.errors.NoSpace`
    is raised.
    """
    paths: dict[str, Path] = {}
    full: NoSpace | None = None
    for write in writers:
        try:
            paths.update(write())
        except NoSpace as exc:
            full = full or exc
    if full is not None:
        raise full
    return paths
