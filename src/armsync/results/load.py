"""A :class:`~armsync.results.result.Result` read back from a run directory of ``armsync run``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from armsync.config.files import load_scenario
from armsync.errors import InputError
from armsync.results.result import SIGNALS, Failure, Result
from armsync.results.timeseries import TIMESERIES_FILES, read_timeseries, timeseries_file

STATUSES = ("ok", "singular", "diverged", "interrupted")
ARMS = ("leader", "virtual", "follower")


def _json(path: Path, required: bool) -> Any:
    if not path.is_file():
        if required:
            raise InputError(f"{path}: missing (not a run directory written by 'armsync run'?)")
        return None
    try:
        return json.loads(path.read_text("utf-8"))
    except (ValueError, OSError) as exc:  # JSON and UTF-8 errors are ValueErrors
        raise InputError(f"{path}: not a readable JSON file ({type(exc).__name__}: "
                         f"{exc})") from None


def _failure(path: Path, doc: Any) -> Failure | None:
    if doc is None:
        return None
    try:
        failure = Failure(doc["arm"], float(doc["t_s"]), str(doc["reason"]))
    except (TypeError, KeyError, ValueError):
        raise InputError(f"{path}: failure: expected arm, t_s and reason, got {doc!r}") from None
    if failure.arm not in ARMS:
        raise InputError(f"{path}: failure.arm: expected one of {', '.join(ARMS)}, "
                         f"got {failure.arm!r}")
    return failure


def load_result(directory: str | Path) -> Result:
    """Read the run in ``directory`` (written by ``armsync run`` or ``save_result``).

    Reads ``scenario.toml``, the time series (``timeseries.parquet`` or
    ``timeseries.csv``, the first there of :data:`armsync.results.timeseries.TIMESERIES_FILES`),
    ``metrics.json`` (status, failure, wall time, hardware) and ``versions.json``.

    Parameters
    ----------
    directory : str or Path
        The run directory.

    Returns
    -------
    Result
        The run; its signals as saved (the CSV keeps 12 significant digits, Parquet all).

    Raises
    ------
    InputError
        If a file is missing or not readable; the message names it.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"{directory}: not a directory (expected a run directory of "
                         "'armsync run')")
    scen = directory / "scenario.toml"
    if not scen.is_file():
        raise InputError(f"{scen}: missing (not a run directory written by 'armsync run'?)")
    try:
        scenario = load_scenario(scen)
    except InputError:
        raise
    except (ValueError, OSError) as exc:
        raise InputError(f"{scen}: not a readable scenario ({type(exc).__name__}: "
                         f"{exc})") from None
    ts = timeseries_file(directory)
    if ts is None:
        raise InputError(f"{directory}: no {' or '.join(reversed(TIMESERIES_FILES))}")
    t, signals = read_timeseries(ts)
    absent = [name for name in SIGNALS if name not in signals]
    if absent:
        raise InputError(f"{ts}: no columns for {', '.join(absent)}")
    for name, arm in (("q_m", scenario.leader), ("q", scenario.follower)):
        if signals[name].shape[1] != arm.n:
            raise InputError(f"{ts}: {name} has {signals[name].shape[1]} components, but "
                             f"the arm in {scen.name} has {arm.n} joints")
    path = directory / "metrics.json"
    metrics = _json(path, required=True)
    if not isinstance(metrics, dict) or metrics.get("status") not in STATUSES:
        got = metrics.get("status") if isinstance(metrics, dict) else metrics
        raise InputError(f"{path}: status: expected one of {', '.join(STATUSES)}, got {got!r}")
    try:
        wall = float(metrics.get("wall_time_s", float("nan")))
    except (TypeError, ValueError):
        raise InputError(f"{path}: wall_time_s: expected a number, got "
                         f"{metrics['wall_time_s']!r}") from None
    versions = _json(directory / "versions.json", required=False) or {}
    if not isinstance(versions, dict):
        raise InputError(f"{directory / 'versions.json'}: expected an object of versions")
    return Result(scenario, t, signals, metrics["status"], _failure(path, metrics.get("failure")),
                  wall, {str(k): str(v) for k, v in versions.items()},
                  dict(metrics.get("hardware") or {}))
