"""Writing a result directory: figure, time series, metrics, scenario (all atomic)."""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import numpy as np

from armsync.analysis.metrics import compute_metrics
from armsync.atomic import write_text_atomic
from armsync.errors import InputError
from armsync.models.base import Array
from armsync.plots import figure2, save_figure
from armsync.result import SIGNALS, Result
from armsync.scenario import to_toml


def _names(result: Result) -> list[str]:
    """SIGNALS first, then any extra signals of the run (measured values, commands)."""
    return [*SIGNALS, *[k for k in result.signals if k not in SIGNALS]]


def timeseries_columns(result: Result) -> list[str]:
    """CSV column names: ``t`` then ``<signal>_<component>`` (components from 1)."""
    cols = ["t"]
    for name in _names(result):
        cols += [f"{name}_{i + 1}" for i in range(result[name].shape[1])]
    return cols


def timeseries_csv(result: Result) -> str:
    """The time series as CSV text, one row per controller sample."""
    data = np.column_stack([result.t] + [result[name] for name in _names(result)])
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(timeseries_columns(result)),
               comments="", fmt="%.12g")
    return buf.getvalue()


def read_timeseries(path: Path) -> tuple[Array, dict[str, Array]]:
    """Read ``timeseries.csv``: the time axis and each signal as an ``(N, k)`` array.

    Parameters
    ----------
    path : Path
        A CSV file with a header row ``t,<signal>_1,<signal>_2,...`` (components from 1)
        and one row per sample, as :func:`armsync.outputs.timeseries_csv` writes it.

    Returns
    -------
    t : ndarray, shape (N,)
        Sample times [s].
    signals : dict of str to ndarray, shape (N, k)
        The components of each signal, in the order of their numbers.

    Raises
    ------
    ValueError
        If the header or the data are not of that form, or there are no samples.
    """
    try:
        with open(path, encoding="utf-8") as f:
            names = f.readline().strip().split(",")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (CSV)") from None
    if names[0] != "t":
        raise InputError(f"{path}: expected a header row starting with 't', got {names[0]!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
        try:
            data: Array = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as exc:
            raise InputError(f"{path}: not a table of numbers ({exc})") from None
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


def save_result(result: Result, directory: str | Path) -> dict[str, Path]:
    """Write ``figure2.png``, ``timeseries.csv``, ``metrics.json``, ``scenario.toml``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(result)
    metrics_doc = dict(metrics)
    paths = {
        "timeseries": write_text_atomic(directory / "timeseries.csv", timeseries_csv(result)),
        "metrics": write_text_atomic(directory / "metrics.json",
                                     json.dumps(metrics_doc, indent=2) + "\n"),
        "scenario": write_text_atomic(directory / "scenario.toml", to_toml(result.scenario)),
        "versions": write_text_atomic(directory / "versions.json",
                                      json.dumps(result.versions, indent=2) + "\n"),
        "figure2": save_figure(figure2(result), directory / "figure2.png"),
    }
    return paths
