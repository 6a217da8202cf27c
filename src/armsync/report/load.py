"""Reading an output directory: which kind it is and what it holds."""

from __future__ import annotations

import csv
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from armsync.errors import InputError
from armsync.results.load import load_result
from armsync.results.result import Result
from armsync.results.timeseries import timeseries_file

Kind = Literal["run", "theory", "frontier", "comparison", "sweep-gains", "sweep"]

#: The file that marks each kind of output directory, in the order they are tried.
MARKERS: tuple[tuple[Kind, str], ...] = (
    ("theory", "stability.json"), ("run", "metrics.json"), ("frontier", "frontier.csv"),
    ("comparison", "comparison.csv"),
    ("sweep-gains", "gain_sweep.csv"), ("sweep", "sweep.json"))


@dataclass(frozen=True)
class OutputDir:
    """Everything a report shows of one output directory."""

    path: Path
    kind: Kind
    command: dict[str, Any] | None
    versions: dict[str, str]
    scenario: dict[str, Any] | None
    metrics: dict[str, Any] | None
    result: Result | None = None
    """The run of a run or theory directory (:func:`armsync.results.load.load_result`)."""
    rows: list[dict[str, Any]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    images: list[Path] = field(default_factory=list)


def _read(path: Path, parse: Any, what: str) -> Any:
    """``parse(path)``; a file that is not ``what`` is an :class:`InputError` naming it."""
    try:
        return parse(path)
    except InputError:
        raise
    except (ValueError, OSError) as exc:  # JSON, TOML, Parquet, UTF-8 errors are ValueErrors
        raise InputError(f"{path}: not a readable {what} ({type(exc).__name__}: {exc})") from None


def _json(path: Path) -> Any:
    return _read(path, lambda p: json.loads(p.read_text("utf-8")), "JSON file") \
        if path.is_file() else None


def _csv_rows(path: Path) -> list[dict[str, Any]]:
    def value(text: str) -> Any:
        try:
            return float(text)
        except ValueError:
            return text or None

    with path.open(newline="", encoding="utf-8") as f:
        return [{k: value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _kind(path: Path) -> Kind:
    for kind, marker in MARKERS:
        if (path / marker).is_file():
            return kind
    names = ", ".join(m for _, m in MARKERS)
    raise InputError(f"DIR: {path} is not an armsync output directory (none of {names})")


def load_output_dir(path: Path) -> OutputDir:
    """Read ``path`` (a run, theory, frontier, comparison, sweep-gains or sweep directory)."""
    if not path.is_dir():
        raise InputError(f"DIR: {path} is not a directory")
    kind = _kind(path)
    scen = path / "scenario.toml"
    scenario = (_read(scen, lambda p: tomllib.loads(p.read_text("utf-8")), "TOML file")
                if scen.is_file() else None)
    result: Result | None = None
    rows: list[dict[str, Any]] = []
    extra: dict[str, Any] = {}
    if kind in ("run", "theory"):
        if timeseries_file(path) is None:
            raise InputError(f"DIR: {path} has metrics.json but no timeseries.csv "
                             "(or timeseries.parquet)")
        # the scenario too: the figures map x_m, x_v as metrics.json does ([mapping])
        result = _read(path, load_result, "run directory")
        extra["stability"] = _json(path / "stability.json")
    elif kind == "comparison":
        rows = _read(path / "comparison.csv", _csv_rows, "CSV table")
    elif kind == "frontier":
        rows = _read(path / "frontier.csv", _csv_rows, "CSV table")
        extra["frontier"] = _json(path / "frontier.json")
    elif kind == "sweep-gains":
        rows = _read(path / "gain_sweep.csv", _csv_rows, "CSV table")
        extra["gain_sweep"] = _json(path / "gain_sweep.json")
    else:
        import pyarrow.parquet as pq

        table = path / "results.parquet"
        rows = (_read(table, lambda p: pq.read_table(p).to_pylist(), "Parquet table")
                if table.is_file() else [])
        extra["sweep"] = _json(path / "sweep.json")
        extra["timings"] = _json(path / "timings.json")
    images = sorted(p for p in path.iterdir() if p.suffix in (".png", ".gif"))
    return OutputDir(path, kind, _json(path / "command.json"), _json(path / "versions.json") or {},
                     scenario, _json(path / "metrics.json"), result, rows, extra, images)
