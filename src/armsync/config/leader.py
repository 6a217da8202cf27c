"""Where the leader comes from: simulated (the paper's tracker) or a recording.

``[leader] source = "recorded"`` replays a recording of a real leader's joint positions
(``[leader.recording]``, :class:`RecordedLeader`); the rest of ``[leader]`` is still the
leader's model, whose kinematic copy is the virtual manipulator. A recorded leader has
no plant and no controller: at each controller tick the follower side sees the latest
sample whose time stamp has passed (:mod:`armsync.recording.hold`). Also here: the
number checks the config tables share (:func:`vector`, :func:`positive`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from armsync.models.base import ArmModel, Array
from armsync.recording import FORMATS, Recording, check_limits, format_of, load
from armsync.recording.checks import OFFSET_MAX
from armsync.recording.hold import central_velocity

#: Where the leader's joint positions come from (``[leader] source``).
LEADER_SOURCES = ("simulated", "recorded")
#: Length [m] of the ``[path]`` of a recorded leader that gives none (nothing tracks it).
UNUSED_PATH_M = 1e-3
#: Keys of ``[leader.recording]`` for every format; other keys go to the reader of a
#: LeRobot or ROS recording (``episode``, ``feature``, ``topic``, ...).
RECORDING_KEYS = ("path", "format", "time_column", "joint_columns", "units", "offsets",
                  "signs", "joint_limit_tolerance")


def vector(value: object, n: int, name: str) -> tuple[float, ...]:
    """``n`` finite numbers from a scenario value; ``ValueError`` naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a list of {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected {n} numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite")
    return tuple(float(v) for v in arr)


def positive(value: float, name: str) -> None:
    """Check that ``value`` is a finite number > 0; ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")

#: A joint speed no recording of an arm without velocity limits exceeds [rad/s]: ten
#: times the 1 rad/s of the paper's 1 m/s speed cap on its 1 m links.
MAX_SPEED = 10.0


def joint_limits(arm: ArmModel) -> tuple[Array, Array]:
    """``(lower, upper)`` joint limits [rad] of a model (``-inf``/``inf``: none).

    ``Planar2``: its joint stops; a URDF arm: Pinocchio's position limits.
    """
    n = arm.n
    if hasattr(arm, "q1_min"):
        return (np.array([arm.q1_min, arm.q2_min]),  # type: ignore[attr-defined]
                np.array([arm.q1_max, arm.q2_max]))  # type: ignore[attr-defined]
    model = getattr(arm, "model", None)
    if model is not None and hasattr(model, "lowerPositionLimit"):
        lo = np.asarray(model.lowerPositionLimit, dtype=float)[:n]
        hi = np.asarray(model.upperPositionLimit, dtype=float)[:n]
        none = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi <= lo) | (np.abs(hi) > 1e10)
        return np.where(none, -np.inf, lo), np.where(none, np.inf, hi)
    return np.full(n, -np.inf), np.full(n, np.inf)


def velocity_limits(arm: ArmModel) -> Array:
    """The joints' speed limits [rad/s]: a URDF's ``velocityLimit``, else :data:`MAX_SPEED`."""
    n = arm.n
    speed = np.full(n, MAX_SPEED)
    model = getattr(arm, "model", None)
    if model is not None and hasattr(model, "velocityLimit"):
        v = np.asarray(model.velocityLimit, dtype=float)[:n]
        if v.size == n:
            speed = np.where(np.isfinite(v) & (v > 0), v, MAX_SPEED)
    return speed


#: The plausible range [rad] of a joint without limits: one turn either way of zero.
UNLIMITED_RANGE = 2.0 * math.pi


def joint_range(arm: ArmModel) -> tuple[Array, Array]:
    """``(lower, upper)`` [rad]: the arm's joint limits, ``-+UNLIMITED_RANGE`` where none.

    What a joint position may plausibly be: a null-space posture, a recorded sample.
    """
    lo, hi = joint_limits(arm)
    return (np.where(np.isfinite(lo), lo, -UNLIMITED_RANGE),
            np.where(np.isfinite(hi), hi, UNLIMITED_RANGE))


@dataclass(frozen=True, eq=False)
class RecordedLeader:
    """The ``[leader.recording]`` table, and the recording it names (read and checked).

    Parameters
    ----------
    path : str
        The recording (a file, or a LeRobot/rosbag2 folder), relative to the scenario
        file (made absolute when the file is read).
    format : {"csv", "parquet", "lerobot", "mcap", "rosbag"}, optional
        Default: from the suffix of ``path``.
    time_column : str
        The column of time stamps [s] (CSV/Parquet); stamps are taken relative to the
        first sample.
    joint_columns : list of str
        The leader model's joints, in its order, by the recording's column/joint names.
    units : {"rad", "deg"}
        Of the recorded values.
    offsets, signs : list of float
        Calibration per joint: ``q = sign * raw + offset`` [rad], ``raw`` in radians;
        default 0 and 1 (signs must be +1 or -1, offsets at most
        :data:`armsync.recording.checks.OFFSET_MAX` in size).
    joint_limit_tolerance : float
        How far [rad] a calibrated value may lie outside the leader model's joint
        limits before the recording is refused.
    options : dict
        The keys of the table for a LeRobot or ROS reader, passed on as they are.
    """

    path: str
    format: str | None = None
    time_column: str = "t"
    joint_columns: tuple[str, ...] = ()
    units: str = "rad"
    offsets: tuple[float, ...] | None = None
    signs: tuple[float, ...] | None = None
    joint_limit_tolerance: float = 0.02
    options: dict[str, Any] = field(default_factory=dict)
    n: int = 2
    data: Recording = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = "leader.recording"
        if not isinstance(self.path, str) or not self.path:
            raise ValueError(f"{p}.path: expected the recording's path")
        fmt = self.format or format_of(self.path)
        if fmt not in FORMATS:
            raise ValueError(f"{p}.format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
        object.__setattr__(self, "format", fmt)
        if fmt in ("csv", "parquet") and self.options:
            raise ValueError(f"{p}.{sorted(self.options)[0]}: unknown key; expected one of "
                             f"{', '.join(RECORDING_KEYS)}")
        cols = self.joint_columns
        if not isinstance(cols, list | tuple) or not all(isinstance(c, str) for c in cols):
            raise ValueError(f"{p}.joint_columns: expected a list of column names")
        if fmt in ("csv", "parquet") and len(cols) != self.n:
            raise ValueError(f"{p}.joint_columns: {len(cols)} columns, the leader model has "
                             f"{self.n} joints (one column each, in its order)")
        object.__setattr__(self, "joint_columns", tuple(cols))
        if self.units not in ("rad", "deg"):
            raise ValueError(f"{p}.units: expected 'rad' or 'deg', got {self.units!r}")
        if not isinstance(self.time_column, str):
            raise ValueError(f"{p}.time_column: expected a column name")
        off = vector(self.offsets if self.offsets is not None else [0.0] * self.n, self.n,
                     f"{p}.offsets")
        sig = vector(self.signs if self.signs is not None else [1.0] * self.n, self.n,
                     f"{p}.signs")
        if any(s not in (1.0, -1.0) for s in sig):
            raise ValueError(f"{p}.signs: each must be 1 or -1, got {list(sig)}")
        big = next((k for k, v in enumerate(off) if abs(v) > OFFSET_MAX), None)
        if big is not None:
            raise ValueError(f"{p}.offsets: joint {big + 1}: {off[big]:g} is no calibration "
                             f"offset (at most {OFFSET_MAX:g} rad in size, in radians even for "
                             "units = \"deg\")")
        object.__setattr__(self, "offsets", off)
        object.__setattr__(self, "signs", sig)
        tol = self.joint_limit_tolerance
        if isinstance(tol, bool) or not isinstance(tol, int | float) or not tol >= 0:
            raise ValueError(f"{p}.joint_limit_tolerance: expected a number >= 0, got {tol!r}")
        spec = {**self.options, **self.table()}
        object.__setattr__(self, "data", load(spec, Path("."), self.n))

    def table(self) -> dict[str, Any]:
        """The ``[leader.recording]`` table of this recording (defaults filled in)."""
        return {"path": self.path, "format": self.format, "time_column": self.time_column,
                "joint_columns": list(self.joint_columns), "units": self.units,
                "offsets": list(self.offsets or ()), "signs": list(self.signs or ()),
                "joint_limit_tolerance": self.joint_limit_tolerance, **self.options}

    def check(self, leader: ArmModel) -> None:
        """Refuse values beyond the leader model's joint limits (more than the tolerance)."""
        lo, hi = joint_limits(leader)
        names = self.joint_columns or self.data.names
        check_limits(self.data, lo, hi, float(self.joint_limit_tolerance), tuple(names))


def anchor_recording(raw: dict[str, Any], folder: Path) -> dict[str, Any]:
    """``raw`` with a relative ``leader.recording.path`` made absolute from ``folder``.

    ``folder`` is that of the scenario file (or built-in) that sets the path.
    """
    table = raw.get("leader", {}).get("recording") if isinstance(raw.get("leader"), dict) \
        else None
    if not isinstance(table, dict) or not isinstance(table.get("path"), str):
        return raw
    path = folder / table["path"]
    try:
        path = path.resolve()
    except (RuntimeError, OSError):  # a symbolic link loop: refused, by name, when read
        path = path.absolute()
    return {**raw, "leader": {**raw["leader"], "recording": {**table, "path": str(path)}}}


def split_leader(values: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """``[leader]`` split into the model's keys and the ``[leader.recording]`` table.

    ``None`` for a simulated leader.

    Raises
    ------
    ValueError
        Naming ``leader.source`` or ``leader.recording``.
    """
    values = dict(values)
    source = values.pop("source", "simulated")
    table = values.pop("recording", None)
    if source not in LEADER_SOURCES:
        raise ValueError(f"leader.source: expected one of {', '.join(LEADER_SOURCES)}, "
                         f"got {source!r}")
    if source == "simulated":
        if table is not None:
            raise ValueError("leader.recording: only for leader.source = 'recorded'")
        return values, None
    if not isinstance(table, dict):
        raise ValueError("leader.recording: a recorded leader needs the table "
                         "[leader.recording] (path, time_column, joint_columns, units)")
    if "path" not in table:
        raise ValueError("leader.recording.path: missing")
    return values, dict(table)


def recorded_leader(table: dict[str, Any], leader: ArmModel) -> RecordedLeader:
    """The checked recording of a ``[leader.recording]`` table for the model ``leader``."""
    known = {k: v for k, v in table.items() if k in RECORDING_KEYS}
    options = {k: v for k, v in table.items() if k not in RECORDING_KEYS}
    return RecordedLeader(**known, options=options, n=leader.n)


def recorded_defaults(table: str, values: dict[str, Any], rec: RecordedLeader,
                      leader: ArmModel) -> dict[str, Any]:
    """A table's values with what a recorded leader sets: ``t_end``, ``initial.x_m``, ``[path]``.

    ``simulation.t_end`` defaults to the recording's length (down to the controller
    grid); ``initial.x_m`` is the recording's first sample (a value in the file is
    replaced: the recording is where the leader is). ``[path]`` may be left out: the
    leader tracks none, and its ``x_d`` (plots only) is then a still point,
    :data:`UNUSED_PATH_M` from the first sample.
    """
    if table == "simulation" and "t_end" not in values:
        rate = values.get("sample_rate_hz", 1000.0)
        if isinstance(rate, int | float) and not isinstance(rate, bool) and rate > 0:
            steps = math.floor(rec.data.duration * rate + 1e-9)
            return {**values, "t_end": max(steps, 1) / rate}
    if table == "initial":
        return {**values, "x_m": [float(v) for v in leader.fk(rec.data.q[0])]}
    if table == "path" and not values:  # none given: a recorded leader tracks no path
        x0 = [float(v) for v in leader.fk(rec.data.q[0])]
        return {"x_start": x0, "x_end": [x0[0] + UNUSED_PATH_M, *x0[1:]], "t_f": 1.0,
                "t_c": 0.25, "v_max": 1.0}
    return values


def check_recorded(sc: Any) -> None:
    """What a recorded leader needs of the rest of the scenario (nothing if simulated).

    ``sc`` is the :class:`armsync.config.Scenario` being built (not imported: config
    imports this module).
    """
    rec = sc.recording
    if rec is None:
        return
    if not isinstance(rec, RecordedLeader):
        raise ValueError("leader.recording: expected a RecordedLeader")
    if sc.simulation.mode == "continuous":
        raise ValueError("simulation.mode: a recorded leader is sampled data; it needs "
                         "mode = 'sampled' (the controller sees it at its ticks)")
    if rec.n != sc.leader.n or rec.data.q.shape[1] != sc.leader.n:
        raise ValueError(f"leader.recording: {rec.data.q.shape[1]} joints, the leader model "
                         f"has {sc.leader.n}")
    rec.check(sc.leader)


def check_plausible(rec: RecordedLeader, leader: ArmModel) -> None:
    """Refuse a recording that the leader arm cannot have made (degrees read as radians).

    A sample beyond :func:`joint_range` (the limits themselves
    are the recording's own check; this adds one turn, 2 pi, either way for a joint without
    limits, such as a two-link arm's) by more than ``joint_limit_tolerance``, or a joint
    speed (:func:`armsync.recording.hold.central_velocity`) above the leader's velocity
    limits (:func:`velocity_limits`: a URDF's ``velocityLimit``, else :data:`MAX_SPEED`).
    Values beyond 2 pi in a recording read as radians get the ``--units deg`` hint.

    Raises
    ------
    ValueError
        Naming ``leader.recording``, the file, the row and the column.
    """
    data = rec.data
    names = rec.joint_columns or data.names
    lo, hi = joint_range(leader)
    tol = float(rec.joint_limit_tolerance)
    with np.errstate(invalid="ignore"):
        out = (data.q < lo - tol) | (data.q > hi + tol)
        big = rec.units == "rad" and bool(np.nanmax(np.abs(data.q)) > 2.0 * np.pi)
    hint = ("; the values look like degrees: use --units deg (armsync teleop), units = "
            "\"deg\" in [leader.recording]" if big else "")
    where = f"leader.recording: {data.source}"
    if out.any():
        i, j = (int(v) for v in np.argwhere(out)[0])
        raise ValueError(f"{where}: {data.where(i + 1)}, column {names[j]!r}: "
                         f"{data.q[i, j]:.6g} rad is outside the leader's joint range "
                         f"[{lo[j]:.4g}, {hi[j]:.4g}] (its limits; -+2 pi for a joint "
                         f"without){hint}")
    speed = np.abs(central_velocity(data.t, data.q))
    limit = velocity_limits(leader)
    with np.errstate(invalid="ignore"):
        fast = speed > limit
    if fast.any():
        i, j = (int(v) for v in np.argwhere(fast)[0])
        raise ValueError(f"{where}: {data.where(i + 1)}, column {names[j]!r}: at t = "
                         f"{data.t[i]:.6g} s the joint moves at {speed[i, j]:.4g} rad/s, "
                         f"more than the leader's velocity limit {limit[j]:.4g} rad/s (a "
                         f"URDF's velocityLimit, else 10 rad/s){hint}")
