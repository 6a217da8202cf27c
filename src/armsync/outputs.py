"""Writing a result directory: figure, time series, metrics, scenario (all atomic)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from armsync.atomic import write_text_atomic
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


def save_result(result: Result, directory: Path) -> dict[str, Path]:
    """Write ``figure2.png``, ``timeseries.csv``, ``metrics.json``, ``scenario.toml``."""
    directory.mkdir(parents=True, exist_ok=True)
    metrics = result.metrics()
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
