"""ROS ``sensor_msgs/msg/JointState`` recordings as a recorded leader trajectory.

Three containers, read without a ROS installation:

- an MCAP file (``*.mcap``) of ROS 2 messages, with ``mcap`` and ``mcap-ros2-support``
  (the message definitions are in the file);
- a ROS 2 bag folder (``metadata.yaml`` with sqlite3 or mcap storage) or a ROS 1 ``*.bag``
  file, with ``rosbags``' ``AnyReader`` (types from the bag, else ROS 2 Humble's type store).

The optional extra ``ros`` installs them: ``pip install 'armsync[ros]'``.

Each message contributes one sample. Its joints are picked by name (messages may order
``name`` differently); a message without one of the joints gives NaN for it (a missing
sample). Messages with the same stamp are one sample (a robot whose arm and gripper publish
separately). The time is ``header.stamp`` (the log time where the stamp is zero), made
relative to the first sample, in order of time. Positions are the message's numbers: radians
for revolute joints by the ROS convention (REP 103).
"""

from __future__ import annotations

import sqlite3
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from armsync.errors import InputError
from armsync.recording.checks import check_path, joints_of, unique_joints

#: The message type read, in its ROS 2 and ROS 1 spellings.
JOINT_STATE = ("sensor_msgs/msg/JointState", "sensor_msgs/JointState")
EXTRA = "pip install 'armsync[ros]'"
#: The 8 bytes an MCAP file begins and ends with.
MCAP_MAGIC = b"\x89MCAP0\r\n"

#: (stamp [ns], log time [ns], names, positions) of one message.
Sample = tuple[int, int, list[str], Any]


def read(spec: dict[str, Any], base: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Time, joint positions and joint names of the JointState messages of one topic.

    Parameters
    ----------
    spec : dict
        The ``[leader.recording]`` table: ``path`` (an ``.mcap`` file, a ROS 2 bag folder or
        a ROS 1 ``.bag`` file, relative to ``base``), ``topic`` (default: the only
        JointState topic), ``joints`` (or ``joint_columns``: names in the leader model's
        order; default: the names of the first message, in its order).
    base : Path
        The folder ``path`` is relative to (the scenario file's).

    Returns
    -------
    t : ndarray, shape (N,)
        Seconds from the first sample, increasing.
    q : ndarray, shape (N, n)
        Positions of the joints, NaN where a message lacks a joint.
    names : list of str
        The joint names.

    Raises
    ------
    InputError
        A missing, unreadable or malformed file, a missing or ambiguous topic, a joint that
        no message has, or a missing optional dependency (naming the extra to install).
    """
    path = base / str(spec.get("path", ""))
    mcap = path.suffix == ".mcap"
    check_path(path, "mcap" if mcap else "rosbag")
    topic = spec.get("topic")
    if topic is not None and not isinstance(topic, str):
        raise InputError(f"leader.recording.topic: expected a topic name, got {topic!r}")
    joints = joints_of(spec, path)
    if mcap:
        samples = list(_mcap(path, topic))
    else:
        samples = list(_rosbags(path, topic))
    return _table(samples, joints, path)


def _choose(path: Path, types: dict[str, str], topic: str | None) -> str:
    """The topic to read: ``topic`` if it is a JointState topic, else the only one."""
    states = sorted(k for k, v in types.items() if v in JOINT_STATE)
    if topic is None:
        if len(states) != 1:
            raise InputError(f"{path}: {len(states)} JointState topics {states}: name one "
                             "with leader.recording.topic")
        return states[0]
    if topic not in types:
        raise InputError(f"{path}: no topic {topic!r} (leader.recording.topic); "
                         f"JointState topics: {states}, all topics: {sorted(types)}")
    if types[topic] not in JOINT_STATE:
        raise InputError(f"{path}: topic {topic!r} is {types[topic]}, not "
                         f"sensor_msgs/msg/JointState (leader.recording.topic)")
    return topic


def _mcap(path: Path, topic: str | None) -> Iterator[Sample]:
    try:
        from mcap.exceptions import McapError
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
    except ImportError:
        raise InputError(f"{path}: reading MCAP needs the optional extra: {EXTRA}") from None
    size = path.stat().st_size
    if size <= 2 * len(MCAP_MAGIC):
        raise InputError(f"{path}: not a readable MCAP file ({size} bytes: no records "
                         "between the magic bytes)")
    try:
        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            if summary is None:
                raise InputError(f"{path}: an MCAP file without a summary (not finished?)")
            types = {c.topic: summary.schemas[c.schema_id].name
                     for c in summary.channels.values() if c.schema_id in summary.schemas}
            chosen = _choose(path, types, topic)
            decoded = reader.iter_decoded_messages(topics=[chosen])
            for i, (_, _, message, msg) in enumerate(decoded):
                yield _sample(msg, message.log_time, path, chosen, i)
    except InputError:
        raise
    except (McapError, struct.error, EOFError, OSError, ValueError, KeyError,
            IndexError) as exc:
        raise InputError(f"{path}: not a readable MCAP file ({type(exc).__name__}: "
                         f"{exc})") from None


def _rosbags(path: Path, topic: str | None) -> Iterator[Sample]:
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InputError(f"{path}: reading ROS bags needs the optional extra: {EXTRA}") from None
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            chosen = _choose(path, types, topic)
            connections = [c for c in reader.connections if c.topic == chosen]
            messages = reader.messages(connections=connections)
            for i, (connection, log_time, raw) in enumerate(messages):
                msg: Any = reader.deserialize(raw, connection.msgtype)
                yield _sample(msg, log_time, path, chosen, i)
    except InputError:
        raise
    except (AnyReaderError, OSError, sqlite3.Error, struct.error, ValueError, KeyError,
            IndexError, AssertionError) as exc:
        raise InputError(f"{path}: not a readable ROS bag ({type(exc).__name__}: "
                         f"{exc})") from None


def _sample(msg: Any, log_time: int, path: Path, topic: str, i: int) -> Sample:
    """One message as a sample; a message whose schema lacks a field is refused.

    The stamp is ``header.stamp`` in nanoseconds (ROS 2 ``sec``/``nanosec``, ROS 1
    ``sec``/``nsec``).
    """
    stamp: Any = getattr(getattr(msg, "header", None), "stamp", None)
    nsec: Any = getattr(stamp, "nanosec", getattr(stamp, "nsec", None))
    fields = (("header", getattr(msg, "header", None)), ("header.stamp", stamp),
              ("header.stamp.sec", getattr(stamp, "sec", None)),
              ("header.stamp.nanosec", nsec), ("name", getattr(msg, "name", None)),
              ("position", getattr(msg, "position", None)))
    missing = next((name for name, value in fields if value is None), None)
    if missing is not None:
        raise InputError(f"{path}: topic {topic!r}, message {i}: no field {missing}: its "
                         "schema is not sensor_msgs/msg/JointState (header, name, position)")
    return int(stamp.sec) * 1_000_000_000 + int(nsec), log_time, list(msg.name), msg.position


def _table(samples: list[Sample], joints: list[str] | None,
           path: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Samples in order of time, joints picked by name, equal stamps merged."""
    if not samples:
        raise InputError(f"{path}: the topic has no messages")
    names = list(joints) if joints is not None else samples[0][2]
    if joints is None:
        unique_joints(names, path, "the names of the first message")
    column = {name: k for k, name in enumerate(names)}
    stamps = np.empty(len(samples), np.int64)
    q = np.full((len(samples), len(names)), np.nan)
    for i, (stamp, log_time, msg_names, position) in enumerate(samples):
        position = np.asarray(position, float)
        if position.shape != (len(msg_names),):
            raise InputError(f"{path}: message {i}: {len(msg_names)} names but "
                             f"{position.size} positions")
        stamps[i] = stamp if stamp > 0 else log_time
        for name, value in zip(msg_names, position, strict=True):
            if name in column:
                q[i, column[name]] = value
    absent = [n for k, n in enumerate(names) if np.all(np.isnan(q[:, k]))]
    if absent:
        raise InputError(f"{path}: no message has joint(s) {absent} (leader.recording.joints);"
                         f" the first message names {samples[0][2]}")
    order = np.argsort(stamps, kind="stable")
    stamps, q = stamps[order], q[order]
    new = np.r_[True, np.diff(stamps) > 0]
    group = np.cumsum(new) - 1
    merged = np.full((int(new.sum()), len(names)), np.nan)
    for j in range(len(names)):  # equal stamps: each joint's first value among them
        rows = np.flatnonzero(~np.isnan(q[:, j]))
        groups, first = np.unique(group[rows], return_index=True)
        merged[groups, j] = q[rows[first], j]
    t = (stamps[new] - stamps[0]) * 1e-9
    return t, merged, names
