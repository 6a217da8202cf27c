"""Recorded leaders: read a recording, check it, calibrate it, before a run starts.

:func:`load` reads a ``[leader.recording]`` table's file with the reader of its
``format`` and returns a :class:`Recording`: time stamps [s] from 0 and joint
positions [rad] after the calibration ``q = sign * raw + offset`` (``raw`` in
radians, converted from ``units``). Readers, each ``read(spec, base) -> (t, q, names)``:

``csv``, ``parquet``
    :mod:`armsync.recording.table` (pyarrow).
``lerobot``
    :mod:`armsync.recording.lerobot` (a LeRobot dataset folder).
``mcap``, ``rosbag``
    :mod:`armsync.recording.ros` (``sensor_msgs/JointState``).

The last two are loaded when used; a format whose reader is not installed is refused
with a message. A recording is refused (``InputError``, naming the file, row and
column) for a path that is no regular file (or folder, for a dataset or bag:
:func:`armsync.recording.checks.check_path`), joint names that repeat, stamps that are
missing, not increasing or repeated, stamps that are not seconds (nanoseconds, a
wall-clock time in milliseconds), too few samples, or values outside the leader's joint
limits by more than the tolerance. Rows are counted from 1 at the first sample (CSV
messages also give the file's line).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from armsync.errors import InputError
from armsync.models.base import Array
from armsync.recording.checks import check_path, plain
from armsync.recording.table import row_label

__all__ = ["FORMATS", "SUFFIXES", "Recording", "check_limits", "check_path", "format_of",
           "load", "reader"]

#: Formats, by the module that reads them (below ``armsync.recording``).
FORMATS = {"csv": "table", "parquet": "table", "lerobot": "lerobot", "mcap": "ros",
           "rosbag": "ros"}
#: The format of a path by its suffix (a folder: a LeRobot dataset, or a rosbag2 with
#: a ``metadata.yaml``).
SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".mcap": "mcap"}
#: The time column of each reader, for messages (CSV/Parquet: ``time_column``).
TIME_COLUMNS = {"lerobot": "timestamp", "ros": "header.stamp"}
#: A first stamp beyond this [s] is no wall-clock time in seconds (it would be the year
#: 5138): it is one in milliseconds (now ~1.7e12), microseconds or nanoseconds (~1.7e18).
WALL_CLOCK_MAX_S = 1e11
#: A median step beyond this [s] is no leader's sample period: the stamps are not seconds.
STEP_MAX_S = 60.0
#: Units a time column is mistaken for, by the least stamp (or step) that suggests them.
TIME_UNITS = ((1e17, "nanoseconds", 1e9), (1e14, "microseconds", 1e6),
              (1e11, "milliseconds", 1e3))


@dataclass(frozen=True, eq=False)
class Recording:
    """A checked, calibrated recording: ``t`` ``(N,)`` [s] from 0, ``q`` ``(N, n)`` [rad].

    A NaN row of ``q`` is a missing sample. ``names`` are the joints as the file names
    them; ``source`` is the file (for messages).
    """

    t: Array
    q: Array
    names: tuple[str, ...]
    source: str
    header_line: int = 0
    missing: int = field(init=False)

    def __post_init__(self) -> None:
        for a in (self.t, self.q):
            a.setflags(write=False)
        object.__setattr__(self, "missing", int(np.sum(~np.all(np.isfinite(self.q), axis=1))))

    def where(self, row: int) -> str:
        """``row R`` of a message (1: the first sample), with the line of a text file."""
        return row_label(row, self.header_line)

    @property
    def duration(self) -> float:
        """The time of the last sample [s]."""
        return float(self.t[-1])


def format_of(path: str | Path) -> str:
    """The format of a recording's path by its suffix (or folder layout)."""
    p = Path(path)
    if p.suffix.lower() in SUFFIXES:
        return SUFFIXES[p.suffix.lower()]
    if (p / "meta" / "info.json").is_file():
        return "lerobot"
    if (p / "metadata.yaml").is_file():
        return "rosbag"
    raise InputError(f"leader.recording.format: cannot tell the format of {str(path)!r} from "
                     f"its name; set format to one of {', '.join(FORMATS)}")


def reader(fmt: str) -> Any:
    """The reader module of format ``fmt`` (an ``InputError`` if it is not installed)."""
    name = f"armsync.recording.{FORMATS[fmt]}"
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name == name:
            raise InputError(f"leader.recording.format: {fmt!r} recordings are not supported "
                             f"in this version of armsync (no reader {name})") from None
        raise InputError(f"leader.recording.format: reading {fmt!r} needs a package that is "
                         f"not installed ({exc.name}): pip install 'armsync[ros]'"
                         ) from None


def _check_stamps(src: str, t: Array, where: Any, column: str) -> None:
    """Refuse too few samples, and stamps missing, not increasing, or not in seconds.

    ``column`` names the time column in messages (``time column 't'``).
    """
    if t.size < 2:
        raise InputError(f"{src}: {t.size} sample{'' if t.size == 1 else 's'}; a recording "
                         "needs at least 2")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError(f"{src}: {where(bad[0] + 1)}, {column}: the time stamp is missing")
    step = np.diff(t)
    bad = np.flatnonzero(step <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        what = "repeats" if step[i - 1] == 0.0 else "is before"
        raise InputError(f"{src}: {where(i + 1)}, {column}: the stamp {plain(t[i])} {what} "
                         f"the one of the row before ({plain(t[i - 1])}); stamps must "
                         "increase")
    median = float(np.median(step))
    if abs(t[0]) > WALL_CLOCK_MAX_S:
        unit, factor = next((u, f) for least, u, f in TIME_UNITS if abs(t[0]) >= least)
        why = f"the first, {t[0]:.6g}, is a wall-clock time in {unit}"
    elif median > STEP_MAX_S:
        unit, factor = ("nanoseconds", 1e9) if median >= 1e5 else ("microseconds", 1e6)
        why = (f"a median step of {median:.6g}, which as seconds is one sample every "
               f"{median / 86400:.3g} days")
    else:
        return
    raise InputError(f"{src}: {column}: the stamps look like {unit}, not seconds ({why}); "
                     f"the time column must hold seconds: divide it by {factor:g}")


def _calibrate(raw: Array, spec: dict[str, Any]) -> Array:
    scale = np.pi / 180.0 if spec["units"] == "deg" else 1.0
    signs = np.asarray(spec["signs"], dtype=float)
    offsets = np.asarray(spec["offsets"], dtype=float)
    return signs * (raw * scale) + offsets


def check_limits(rec: Recording, lower: Array, upper: Array, tolerance: float,
                 columns: tuple[str, ...]) -> None:
    """Refuse a recording with a value beyond ``[lower, upper]`` by more than ``tolerance``.

    Raises
    ------
    InputError
        Naming the file, the first such row and its column.
    """
    with np.errstate(invalid="ignore"):
        out = (rec.q < lower - tolerance) | (rec.q > upper + tolerance)
    if out.any():
        i, j = (int(v) for v in np.argwhere(out)[0])
        raise InputError(f"{rec.source}: {rec.where(i + 1)}, column {columns[j]!r}: "
                         f"{rec.q[i, j]:.6g} rad (calibrated) is outside the leader's joint "
                         f"limits [{lower[j]:.6g}, {upper[j]:.6g}] by more than "
                         f"joint_limit_tolerance = {tolerance:g} rad")


def load(spec: dict[str, Any], base: Path, n: int) -> Recording:
    """Read, check and calibrate the recording of a ``[leader.recording]`` table.

    ``spec`` holds the table's keys with their defaults filled in; ``base`` is the
    scenario file's folder; ``n`` the leader's joints.

    Raises
    ------
    InputError
        Naming the file, and the row and column where one is at fault.
    """
    fmt = spec["format"]
    path = Path(spec["path"])
    src = str(path if path.is_absolute() else base / path)
    if FORMATS[fmt] == "table":
        from armsync.recording.table import read_table

        t, raw, names, skip = read_table(spec, base)
        header = skip + 1 if fmt == "csv" else 0
    else:
        t, raw, names = reader(fmt).read(spec, base)
        header = 0

    def where(row: int) -> str:
        return row_label(row, header)

    column = TIME_COLUMNS.get(FORMATS[fmt], spec.get("time_column"))
    t, raw = np.asarray(t, dtype=float), np.asarray(raw, dtype=float)
    if raw.ndim != 2 or raw.shape[1] != n or raw.shape[0] != t.size:
        raise InputError(f"{src}: {raw.shape[-1] if raw.ndim == 2 else '?'} joint columns "
                         f"({', '.join(names)}), the leader has {n} joints")
    _check_stamps(src, t, where, f"time column {column!r}")
    bad = np.argwhere(np.isinf(raw))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise InputError(f"{src}: {where(i + 1)}, column {names[j]!r}: {raw[i, j]} is not a "
                         "finite number (a missing sample is an empty cell or nan)")
    q = _calibrate(raw, spec)
    if not np.all(np.isfinite(q[0])):
        raise InputError(f"{src}: {where(1)}: the first sample must be complete (the "
                         "leader's initial state)")
    return Recording(t - t[0], q, tuple(names), src, header)
