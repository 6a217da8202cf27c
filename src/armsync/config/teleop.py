"""The scenario of ``armsync teleop``: a recording replayed on one arm, followed by another.

``armsync teleop RECORDING --leader ARM --follower ARM`` writes a complete scenario from
parts that exist: the arms' tables come from the built-in scenarios (:data:`ARM_PRESETS`,
:data:`PAIRS`), never from new numbers, and the recording is read by the readers of
:mod:`armsync.recording`. What this module adds:

- ``[leader] source = "recorded"`` with a ``[leader.recording]`` table whose joints are
  resolved: every column but the time column of a CSV/Parquet file, the reader's default
  of a LeRobot dataset or ROS log (:func:`recording_table`);
- ``[mapping] default = "reach"`` (:mod:`armsync.config.mapping`: scale = follower reach /
  leader reach, offset to the follower's home ``initial.x``);
- ``[initial]``: the virtual manipulator starts on the leader's first sample, the follower
  at its home position (that of the built-in scenario its table comes from) with the
  leader's first orientation, so that it starts on the mapped leader (:func:`complete`);
- no ``[path]``: a recorded leader tracks none (:func:`armsync.config.leader.recorded_defaults`
  fills a still one for the plots);
- gains: ``[leader_control]`` and ``[virtual]`` of the leader's built-in scenario,
  ``[follower_control]`` and the controller rate of the follower's (both of the pair's
  scenario where there is one); ``t_end`` is left to its recorded-leader default, the
  recording's length.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armsync.config.files import arm_class, resolve
from armsync.config.leader import recorded_leader, split_leader
from armsync.config.mapping import yaw_of
from armsync.errors import InputError
from armsync.models.base import ArmModel, coordinate_groups
from armsync.recording import check_path, format_of, reader
from armsync.recording.table import table_columns

ROLES = ("leader", "follower")
#: Each arm's table for each role: ``(built-in scenario, its table)``. An arm without a
#: table for a role takes its other one.
ARM_PRESETS: dict[str, dict[str, tuple[str, str]]] = {
    "paper": {"leader": ("paper", "leader"), "follower": ("paper", "follower")},
    "ur5": {"leader": ("ur5-to-ur10", "leader"), "follower": ("z1-to-ur5", "follower")},
    "ur10": {"follower": ("ur5-to-ur10", "follower")},
    "z1": {"leader": ("z1-to-ur5", "leader")},
    "panda": {"follower": ("ur5-to-panda", "follower")},
    "so101": {"leader": ("so101-to-ur5", "leader")},
}
#: Built-in scenarios of a ``(leader, follower)`` pair: both tables and the gains come
#: from it (the arms' coordinates and orientation references agree there).
PAIRS: dict[tuple[str, str], str] = {
    ("paper", "paper"): "paper", ("ur5", "ur10"): "ur5-to-ur10", ("z1", "ur5"): "z1-to-ur5",
    ("ur5", "panda"): "ur5-to-panda", ("so101", "ur5"): "so101-to-ur5",
}
#: Tables taken as they are from the leader's and from the follower's scenario.
LEADER_TABLES = ("leader_control", "virtual")
FOLLOWER_TABLES = ("follower_control",)
#: Options of ``armsync teleop`` by the recording formats they belong to.
FORMAT_OPTIONS = {"episode": ("lerobot",), "feature": ("lerobot",),
                  "norm_mode": ("lerobot",), "topic": ("mcap", "rosbag"),
                  "time_column": ("csv", "parquet")}


@dataclass(frozen=True)
class ArmSource:
    """Where an arm's table comes from: the built-in ``scenario`` and its ``table``."""

    name: str
    role: str
    scenario: str
    table: str

    def describe(self) -> str:
        """``ur5 (the [follower] table of the built-in 'z1-to-ur5')``."""
        return f"{self.name} (the [{self.table}] table of the built-in {self.scenario!r})"


def arm_source(name: str, role: str) -> ArmSource:
    """The preset of arm ``name`` in ``role`` (``InputError`` naming ``--{role}``)."""
    if name not in ARM_PRESETS:
        raise InputError(f"--{role} {name}: no such arm; known: {', '.join(ARM_PRESETS)} "
                         "(armsync.config.teleop.ARM_PRESETS: each arm's table in a built-in "
                         "scenario)")
    tables = ARM_PRESETS[name]
    scenario, table = tables.get(role) or next(iter(tables.values()))
    return ArmSource(name, role, scenario, table)


def sources(leader: str, follower: str) -> tuple[ArmSource, ArmSource]:
    """The leader's and the follower's table: both of the pair's scenario, if it has one."""
    pair = PAIRS.get((leader, follower))
    if pair is not None:
        return (ArmSource(leader, "leader", pair, "leader"),
                ArmSource(follower, "follower", pair, "follower"))
    return arm_source(leader, "leader"), arm_source(follower, "follower")


def preset_scenario(leader: str, follower: str, recording: dict[str, Any]) -> dict[str, Any]:
    """The raw scenario of the pair, without ``[initial]`` (see :func:`complete`).

    ``recording`` is the ``[leader.recording]`` table (:func:`recording_table`).
    ``[leader_control]`` and ``[virtual]`` come from the leader's scenario,
    ``[follower_control]`` and the controller rate from the follower's (one scenario for a
    pair, whose ``[mapping]`` is kept: ``default = "reach"`` fills what it leaves out).
    """
    lead, foll = sources(leader, follower)
    raw_m, raw_f = resolve(lead.scenario), resolve(foll.scenario)
    mapping = dict(raw_f.get("mapping") or {}) if lead.scenario == foll.scenario else {}
    return {
        "name": f"teleop-{leader}-to-{follower}",
        "description": f"{leader} leader replayed from {Path(recording['path']).name}, "
                       f"{follower} follower, mapping by reach (armsync teleop)",
        "leader": {**copy.deepcopy(raw_m[lead.table]), "source": "recorded",
                   "recording": dict(recording)},
        "follower": copy.deepcopy(raw_f[foll.table]),
        **{t: copy.deepcopy(raw_m[t]) for t in LEADER_TABLES if t in raw_m},
        **{t: copy.deepcopy(raw_f[t]) for t in FOLLOWER_TABLES if t in raw_f},
        "simulation": {"mode": "sampled",
                       "sample_rate_hz": raw_f["simulation"].get("sample_rate_hz", 1000.0)},
        "mapping": {**mapping, "default": "reach"},
    }


def home(source: ArmSource) -> list[float]:
    """The arm's home: its initial operational coordinates in the built-in scenario.

    ``initial.x`` of a follower table, ``initial.x_m`` (else ``x_v``) of a leader table.
    """
    initial = resolve(source.scenario).get("initial") or {}
    keys = ("x",) if source.table == "follower" else ("x_m", "x_v")
    value = next((initial[k] for k in keys if k in initial), None)
    if value is None:
        raise InputError(f"--{source.role} {source.name}: the built-in {source.scenario!r} "
                         f"gives no initial.{keys[0]} for its [{source.table}] arm (its home)")
    return [float(v) for v in value]


def arm_model(raw: dict[str, Any], side: str) -> ArmModel:
    """The model of the raw ``[leader]``/``[follower]`` table (``InputError``: the field)."""
    values = dict(raw.get(side) or {})
    try:
        if side == "leader":
            values, _ = split_leader(values)
        cls, values = arm_class(side, values)
        return cls(**values)
    except InputError:
        raise
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(side) else f"{side}.{msg}") from None


def recording_table(path: Path, *, fmt: str | None = None, units: str | None = None,
                    joints: list[str] | None = None, keys: dict[str, Any] | None = None,
                    **options: Any) -> dict[str, Any]:
    """The ``[leader.recording]`` table of ``path``, with its joints named.

    Parameters
    ----------
    path : Path
        The recording: a CSV/Parquet file, a LeRobot dataset folder, an MCAP file or a
        ROS 2 bag folder (format by :func:`armsync.recording.format_of`, or ``fmt``).
    units : {"rad", "deg"}, optional
        Default ``"deg"`` for a LeRobot dataset (motor positions in degrees, or a
        ``norm_mode`` that gives them), else ``"rad"``.
    joints : list of str, optional
        The leader's joints in its order. Default: every column but ``time_column``
        (CSV/Parquet), else the reader's default (LeRobot: the feature's names without
        the gripper; ROS: the names of the first message).
    keys : dict, optional
        More ``[leader.recording]`` keys (the ``--set leader.recording.KEY=VALUE`` items),
        in the table before the recording is read for its joints (``range_deg`` of
        ``norm_mode = "range_m100_100"``).
    **options
        ``episode``, ``feature``, ``norm_mode`` (LeRobot), ``topic`` (ROS),
        ``time_column`` (CSV/Parquet, default ``"t"``); None: not given.

    Raises
    ------
    InputError
        Naming ``RECORDING`` or the option at fault.
    """
    path = Path(path).expanduser().absolute()  # not resolve(): a symlink loop raises there
    if not path.exists() and not path.is_symlink():
        raise InputError(f"RECORDING: {path}: no such file or folder")
    if fmt is None:
        try:
            fmt = format_of(path)
        except InputError:
            raise InputError(f"RECORDING: cannot tell the format of {path} from its name (a "
                             ".csv/.parquet/.mcap file, a LeRobot dataset or a ROS 2 bag "
                             "folder); give --format") from None
    given = {k: v for k, v in options.items() if v is not None}
    for key in given:
        if fmt not in FORMAT_OPTIONS[key]:
            raise InputError(f"--{key.replace('_', '-')}: only for "
                             f"{' and '.join(FORMAT_OPTIONS[key])} recordings; {path.name} "
                             f"is {fmt}")
    check_path(path, fmt)  # a symlink loop, a FIFO, a folder as a file: before opening it
    table: dict[str, Any] = {"path": str(path), "format": fmt,
                             "units": units or ("deg" if fmt == "lerobot" else "rad"), **given,
                             **(keys or {})}
    if fmt in ("csv", "parquet"):
        tcol = table.setdefault("time_column", "t")
        if joints is None:
            columns = table_columns(path, fmt)
            if tcol not in columns:
                raise InputError(f"RECORDING: {path} has no time column {tcol!r} (its "
                                 f"columns: {', '.join(columns)}); name it with --time-column")
            joints = [c for c in columns if c != tcol]
        table["joint_columns"] = list(joints)
    else:
        if joints is None:
            joints = list(reader(fmt).read({**table}, Path("."))[2])
        table["joints"] = list(joints)
    return table


def check_pair(raw: dict[str, Any], leader: ArmModel, follower: ArmModel,
               names: tuple[str, str]) -> None:
    """Refuse a recording whose joints are not the leader's, or arms of other coordinates.

    Raises
    ------
    InputError
        Naming ``RECORDING``, ``--leader``, ``--follower`` and what to change.
    """
    rec = raw["leader"]["recording"]
    joints = rec.get("joint_columns") or rec.get("joints") or []
    if len(joints) != leader.n:
        raise InputError(f"RECORDING: {rec['path']}: {len(joints)} joint(s) "
                         f"({', '.join(map(str, joints))}), but --leader {names[0]} has "
                         f"{leader.n}: name {leader.n} of them with --joints, in the arm's "
                         "order")
    groups = [[(g, s.stop - s.start) for g, s, _ in coordinate_groups(arm)]
              for arm in (leader, follower)]
    if groups[0] != groups[1]:
        what = [getattr(arm, "coordinates", f"planar x, y ({type(arm).__name__})")
                for arm in (leader, follower)]
        raise InputError(f"--leader {names[0]} ({what[0]}) and --follower {names[1]} "
                         f"({what[1]}) have different operational coordinates, and no "
                         "built-in scenario pairs them (armsync.config.teleop.PAIRS: "
                         f"{', '.join('/'.join(k) for k in PAIRS)}); choose other arms, or "
                         "write a scenario (docs/teleoperation.md)")


def first_pose(raw: dict[str, Any], leader: ArmModel) -> np.ndarray:
    """``x_m(0)``: the leader's operational coordinates at the recording's first sample."""
    try:
        rec = recorded_leader(dict(raw["leader"]["recording"]), leader)
    except InputError:
        raise
    except (TypeError, ValueError) as exc:
        raise InputError(str(exc)) from None
    return np.asarray(leader.fk(rec.data.q[0]), dtype=float)


def _yaw(raw: dict[str, Any]) -> float:
    """The yaw of ``[mapping] rotation`` (:func:`armsync.config.mapping.yaw_of`; default 0)."""
    return yaw_of((raw.get("mapping") or {}).get("rotation", 0.0))


def complete(raw: dict[str, Any], leader: ArmModel, follower: ArmModel,
             follower_home: list[float]) -> dict[str, Any]:
    """``raw`` with ``[initial]`` filled in where it is not given.

    ``initial.x_v`` is ``x_m(0)``; ``initial.x`` the follower's home position with the
    leader's first orientation (plus the mapping's yaw), so that with the default mapping
    the follower starts on the mapped leader. ``initial.x_m`` is the recording's first
    sample in any case (:func:`armsync.config.leader.recorded_defaults`).
    """
    raw = dict(raw)
    x_m0 = first_pose(raw, leader)
    initial = dict(raw.get("initial") or {})
    initial.setdefault("x_m", x_m0.tolist())
    initial.setdefault("x_v", x_m0.tolist())
    if "x" not in initial:
        x = np.asarray(follower_home, dtype=float)
        g_m, g = coordinate_groups(leader), coordinate_groups(follower)
        if len(g) > 1 and len(g_m) > 1 and [s for _, s, _ in g] == [s for _, s, _ in g_m]:
            part = g[1][1]
            x = x.copy()
            x[part] = x_m0[part]
            x[part.start] += _yaw(raw)
        initial["x"] = x.tolist()
    raw["initial"] = initial
    return raw


#: ``armsync teleop`` sets ``safety.leader_timeout_s`` to this many median sample periods
#: of the recording when the default would be shorter than two of them.
WATCHDOG_PERIODS = 3.0


def widen_watchdog(raw: dict[str, Any], sc: Any) -> bool:
    """Fit ``safety.leader_timeout_s`` of ``raw`` to a slow recording; whether it changed.

    A recording at 30 fps has a sample every 33 ms: with the default 20 ms watchdog every
    gap would put the controller in safe mode (docs/faults.md). Unless the user set it,
    the timeout becomes :data:`WATCHDOG_PERIODS` median periods when the default is
    shorter than two. ``sc`` is the scenario built from ``raw``.
    """
    safety = raw.setdefault("safety", {})
    if "leader_timeout_s" in safety or sc.recording is None or len(sc.recording.data.t) < 2:
        return False
    period = float(np.median(np.diff(sc.recording.data.t)))
    if sc.safety.leader_timeout_s >= 2.0 * period:
        return False
    safety["leader_timeout_s"] = round(WATCHDOG_PERIODS * period, 6)
    return True


def header(leader: ArmSource, follower: ArmSource) -> str:
    """The comment at the top of the ``scenario.toml`` that ``armsync teleop`` writes."""
    return ("# Written by armsync teleop (the command line is in command.json):\n"
            f"# leader {leader.describe()}, replayed from [leader.recording],\n"
            f"# with [leader_control] and [virtual] of {leader.scenario!r};\n"
            f"# follower {follower.describe()},\n"
            f"# with [follower_control] and the rate of {follower.scenario!r}.\n"
            "# [mapping] default = \"reach\": scale = follower reach / leader reach, offset = "
            "follower home\n# (initial.x) - scale x_m(0) (docs/teleoperation.md).\n"
            "# [path] is UNUSED: a recorded leader tracks no path (it gives the x_d of the "
            "plots).\n"
            "# Run it again: armsync run FILE --out DIR.\n\n")
