"""Checks every recording reader shares.

What a recording's path may be, the joints asked for, and numbers as messages print them.
One place for each rule, called by each reader (:mod:`armsync.recording.table`,
:mod:`~armsync.recording.lerobot`, :mod:`~armsync.recording.ros`), so that a CSV file, a
LeRobot dataset and a ROS log are refused alike.
"""

from __future__ import annotations

import errno
import os
import stat
from collections import Counter
from pathlib import Path
from typing import Any

from armsync.errors import InputError

#: Formats whose recording is a folder (LeRobot: always; rosbag: a ROS 2 bag folder, or a
#: ROS 1 ``.bag`` file). Every other format is one regular file.
FOLDER_FORMATS = {"lerobot": "a LeRobot dataset folder", "rosbag": "a ROS 2 bag folder"}
#: The largest calibration [rad, or m for a prismatic joint]: 16 turns. An offset (or a
#: LeRobot ``range_deg`` end) places a joint's zero; beyond this it is a typo or a unit slip.
OFFSET_MAX = 100.0
#: What ``stat`` says a path is, for those a recording cannot be.
_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"))


def plain(x: Any) -> str:
    """A number as messages print it: ``0.29`` (never ``np.float64(0.29)``)."""
    return repr(float(x))


def check_path(path: Path, fmt: str) -> Path:
    """``path`` if a recording of format ``fmt`` can be read from it; refused before opening.

    A regular file (following symbolic links), or a folder for the formats of
    :data:`FOLDER_FORMATS` (a ``rosbag`` may also be a ROS 1 ``.bag`` file). A FIFO, a
    socket or a device is refused: opening one blocks, or reads something else each time.

    Raises
    ------
    InputError
        Naming ``leader.recording.path`` and the path: missing, a symbolic link loop,
        unreadable, a folder where a file is read (or the reverse), or no regular file.
    """
    where = f"leader.recording.path: {path}"
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise InputError(f"{where}: no such file or folder") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{where}: a symbolic link that leads back to itself (too many "
                             "levels of symbolic links)") from None
        raise InputError(f"{where}: cannot be read ({exc.strerror})") from None
    folder = FOLDER_FORMATS.get(fmt)
    if stat.S_ISDIR(mode):
        if folder is None:
            raise InputError(f"{where}: is a folder, not a {fmt.upper()} file")
        return path
    if stat.S_ISREG(mode):
        if fmt == "lerobot":
            raise InputError(f"{where}: is a file, not {folder}")
        return path
    kind = next((name for test, name in _KINDS if test(mode)), "not a file or folder")
    if folder is None:
        what = "a regular file"
    else:
        what = folder if fmt == "lerobot" else f"a regular file or {folder}"
    raise InputError(f"{where}: is not a regular file ({kind}); a {fmt} recording is {what}")


def unique_joints(names: list[str], source: object, field: str) -> None:
    """Refuse joint names that repeat: one column would drive two of the leader's joints.

    ``source`` is the file (for the message), ``field`` where the names come from
    (``leader.recording.joint_columns``, a feature's ``names``, ...).
    """
    repeated = [(n, c) for n, c in Counter(names).items() if c > 1]
    if repeated:
        name, count = repeated[0]
        times = "twice" if count == 2 else f"{count} times"
        raise InputError(f"{source}: {field}: {name!r} is named {times} "
                         f"({', '.join(map(repr, names))}); each of the leader's joints needs "
                         "its own column")


def joints_of(spec: dict[str, Any], source: object) -> list[str] | None:
    """The joints asked for: ``joints``, or the core's ``joint_columns`` (None: not given).

    Raises
    ------
    InputError
        Both given and different, not a list of names, or a name repeated.
    """
    joints, columns = spec.get("joints"), spec.get("joint_columns") or None
    if joints is not None and columns is not None and list(joints) != list(columns):
        raise InputError(f"leader.recording: joints {joints!r} and joint_columns {columns!r} "
                         "disagree; give one of them")
    key, value = ("joints", joints) if joints is not None else ("joint_columns", columns)
    if value is None:
        return None
    if not isinstance(value, list | tuple) or not value \
            or not all(isinstance(j, str) for j in value):
        raise InputError(f"leader.recording.{key}: expected a list of names, got {value!r}")
    unique_joints(list(value), source, f"leader.recording.{key}")
    return list(value)
