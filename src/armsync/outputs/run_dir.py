"""Writing a result directory: figure, time series, metrics, scenario (all atomic)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from armsync.analysis.metrics import compute_metrics
from armsync.atomic import write_text_atomic
from armsync.config.files import to_toml
from armsync.outputs.plots import figure2, save_figure
from armsync.results.result import Result
from armsync.results.timeseries import write_each, write_timeseries


def save_result(result: Result, directory: str | Path, *, timeseries: str = "csv"
                ) -> dict[str, Path]:
    """Write the time series, ``metrics.json``, ``scenario.toml``, ``figure2.png``.

    ``timeseries`` is ``"csv"`` (``timeseries.csv``), ``"parquet"``
    (``timeseries.parquet``) or ``"both"``. On a full disk every file is still tried, so
    that those that fit are kept (:func:`~armsync.results.timeseries.write_each`).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(result)
    metrics_doc = dict(metrics)
    writers: list[Callable[[], dict[str, Path]]] = [
        lambda: write_timeseries(result, directory, timeseries),
        lambda: {"metrics": write_text_atomic(directory / "metrics.json",
                                              json.dumps(metrics_doc, indent=2) + "\n")},
        lambda: {"scenario": write_text_atomic(directory / "scenario.toml",
                                               to_toml(result.scenario))},
        lambda: {"versions": write_text_atomic(directory / "versions.json",
                                               json.dumps(result.versions, indent=2) + "\n")},
        lambda: {"figure2": save_figure(figure2(result), directory / "figure2.png")},
    ]
    return write_each(writers)
