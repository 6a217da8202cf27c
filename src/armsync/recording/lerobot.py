"""LeRobot datasets (layouts v2.0/v2.1 and v3.0) as a recorded leader trajectory.

A dataset is a folder: ``meta/info.json`` (``codebase_version``, ``fps``, ``features`` with
the ``names`` of each vector feature, ``data_path``, ``chunks_size``) and Parquet files with
one list column per feature plus ``timestamp`` (s), ``frame_index`` and ``episode_index``.
v2.x stores one episode per file (``data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}
.parquet``, episodes listed in ``meta/episodes.jsonl``); v3.0 packs many episodes per file
(``data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet``) and says where each one lies
in ``meta/episodes/chunk-*/file-*.parquet`` (columns ``episode_index``, ``data/chunk_index``,
``data/file_index``, ``dataset_from_index``, ``dataset_to_index``). Read with pyarrow alone:
neither torch nor the ``lerobot`` package is needed; ``meta/info.json`` is checked first
(:mod:`armsync.recording.lerobot_info`).

Units. LeRobot stores motor positions as its motor bus normalizes them, and ``info.json``
does not say how: SO-100/SO-101 body joints are degrees about the middle of the calibrated
range (``MotorNormMode.DEGREES``) or -100..100 over that range (``RANGE_M100_100``, the
default of the so_follower/so_leader configs from June 2025 to February 2026); the gripper is
0..100 (``RANGE_0_100``) in both. :func:`read` returns the file's numbers unless the spec says
what they are: ``norm_mode = "degrees"`` keeps them (degrees), ``norm_mode = "range_m100_100"``
maps them linearly onto ``range_deg`` (per joint ``[min, max]`` in degrees: -100 -> min,
100 -> max; a gripper joint 0 -> min, 100 -> max). Either way the result is in degrees and the
spec must say ``units = "deg"``, which the recording core converts to radians with the
offsets and signs (one conversion, in one place).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from armsync.atomic import write_atomic, write_text_atomic
from armsync.errors import InputError
from armsync.recording.checks import OFFSET_MAX, check_path, joints_of, unique_joints
from armsync.recording.lerobot_info import (
    V2_DATA_PATH,
    V3_DATA_PATH,
    data_path,
    feature_names,
    read_info,
)

NORM_MODES = ("degrees", "range_m100_100")
#: The SO-101 motors in LeRobot's order (``so_follower.py``), feature names ``<motor>.pos``.
SO101_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll",
                "gripper")


def read(spec: dict[str, Any], base: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Time, joint positions and joint names of one episode of a LeRobot dataset.

    Parameters
    ----------
    spec : dict
        The ``[leader.recording]`` table: ``path`` (the dataset folder, relative to ``base``),
        ``episode`` (default 0), ``feature`` (default ``"observation.state"``; or
        ``"action"``), ``joints`` (or ``joint_columns``: names in the leader model's order;
        default every name of the feature without "gripper"), ``norm_mode`` and
        ``range_deg`` (see the module).
    base : Path
        The folder ``path`` is relative to (the scenario file's).

    Returns
    -------
    t : ndarray, shape (N,)
        Seconds from the episode's first frame (``timestamp`` column, else frame_index / fps).
    q : ndarray, shape (N, n)
        Positions of the chosen joints: the file's numbers, or degrees (module docstring).
    names : list of str
        The joint names (``joints``, or the feature's names without a ``.pos`` suffix).

    Raises
    ------
    InputError
        A missing or malformed file, episode, feature or joint; the message names it.
    """
    root = check_path(base / str(spec.get("path", "")), "lerobot")
    meta = root / "meta" / "info.json"
    info = read_info(meta)
    episode = spec.get("episode", 0)
    if isinstance(episode, bool) or not isinstance(episode, int) or episode < 0:
        raise InputError(f"leader.recording.episode: expected an index >= 0, got {episode!r}")
    feature = spec.get("feature", "observation.state")
    all_names = feature_names(info, feature, meta)
    cols, names = _pick(all_names, joints_of(spec, root), root, feature)
    path, table = _episode(root, info, episode, feature)
    values = _matrix(table, feature, len(all_names), path)[:, cols]
    t = _time(table, info, path, episode)
    return t, _degrees(values, names, spec), names


def _bare(name: str) -> str:
    return name.removesuffix(".pos")


def _pick(names: list[str], joints: list[str] | None, root: Path,
          feature: str) -> tuple[list[int], list[str]]:
    """Columns of ``joints`` in the feature, and the joint names.

    ``shoulder_pan`` matches ``shoulder_pan.pos`` and the older ``main_shoulder_pan``.
    """
    if joints is None:
        cols = [i for i, n in enumerate(names) if "gripper" not in n.lower()]
        bare = [_bare(names[i]) for i in cols]
        unique_joints(bare, root / "meta/info.json", f"features.{feature}.names")
        return cols, bare
    cols = []
    for joint in joints:
        hits = [i for i, n in enumerate(names) if _bare(n) == joint] or \
               [i for i, n in enumerate(names) if _bare(n).endswith("_" + joint)]
        if len(hits) != 1:
            what = "no" if not hits else "more than one"
            raise InputError(f"{root}: feature {feature}: {what} element named {joint!r} "
                             f"(leader.recording.joints); its names are {names}")
        if hits[0] in cols:
            raise InputError(f"{root}: feature {feature}: leader.recording.joints "
                             f"{joints[cols.index(hits[0])]!r} and {joint!r} are the same "
                             f"element {names[hits[0]]!r}; each of the leader's joints needs "
                             "its own column")
        cols.append(hits[0])
    return cols, list(joints)


def _episode(root: Path, info: dict[str, Any], episode: int,
             feature: str) -> tuple[Path, pa.Table]:
    """The data file holding ``episode`` and that episode's rows of it."""
    columns = [feature, "timestamp", "frame_index", "episode_index"]
    pattern = data_path(info, root / "meta" / "info.json")
    if info["codebase_version"] != "v3.0":
        chunk = episode // info.get("chunks_size", 1000)
        path = root / pattern.format(episode_chunk=chunk, episode_index=episode)
        if not path.is_file():
            raise InputError(f"{path}: missing: no episode {episode} (leader.recording.episode;"
                             f" the dataset has {info.get('total_episodes', '?')} episodes)")
        return path, _read_table(path, columns, None)
    where, row = _v3_episode_row(root, episode)
    index = {}
    for key in ("data/chunk_index", "data/file_index"):
        value = row.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            what = "missing" if key not in row else "null" if value is None else repr(value)
            raise InputError(f"{where}: episode {episode}: column {key} is {what}; expected "
                             "the index of the data file that holds the episode")
        index[key.removeprefix("data/")] = value
    path = root / pattern.format(**index)
    return path, _read_table(path, columns, episode)


def _v3_episode_row(root: Path, episode: int) -> tuple[Path, dict[str, Any]]:
    """The episodes file that lists ``episode``, and its row there."""
    files = sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not files:
        raise InputError(f"{root / 'meta/episodes'}: no chunk-*/file-*.parquet: not a v3.0 "
                         "dataset folder")
    keys = ["episode_index", "data/chunk_index", "data/file_index"]
    count = 0
    for path in files:
        table = _read_table(path, keys, episode)
        count += 1
        if table.num_rows:
            return path, table.slice(0, 1).to_pylist()[0]
    raise InputError(f"{root / 'meta/episodes'}: no episode {episode} "
                     f"(leader.recording.episode; searched {count} files)")


def _read_table(path: Path, columns: list[str], episode: int | None) -> pa.Table:
    try:
        schema = pq.read_schema(path)
        present = [c for c in columns if c in schema.names]
        if columns[0] not in present:
            raise InputError(f"{path}: no column {columns[0]!r}")
        filters = None if episode is None else [("episode_index", "=", episode)]
        if filters and "episode_index" not in present:
            raise InputError(f"{path}: no column 'episode_index'")
        return pq.read_table(path, columns=present, filters=filters)
    except (pa.ArrowException, OSError) as exc:
        raise InputError(f"{path}: not a readable Parquet file ({exc})") from None


def _matrix(table: pa.Table, feature: str, size: int, path: Path) -> np.ndarray:
    """The list column ``feature`` as a float array (rows, size)."""
    if table.num_rows == 0:
        raise InputError(f"{path}: no frames of the episode")
    column = table.column(feature).combine_chunks()
    if not (pa.types.is_list(column.type) or pa.types.is_large_list(column.type)
            or pa.types.is_fixed_size_list(column.type)):
        raise InputError(f"{path}: column {feature}: expected a list of numbers per frame, "
                         f"got {column.type}")
    lengths = pc.fill_null(pc.list_value_length(column), -1).to_numpy()
    bad = np.flatnonzero(lengths != size)
    if bad.size:
        raise InputError(f"{path}: frame {bad[0]}: column {feature} has "
                         f"{max(int(lengths[bad[0]]), 0)} values, info.json says {size}")
    flat = column.flatten()
    if not (pa.types.is_floating(flat.type) or pa.types.is_integer(flat.type)):
        raise InputError(f"{path}: column {feature}: expected numbers, got {flat.type}")
    return flat.to_numpy(zero_copy_only=False).astype(float).reshape(-1, size)


def _time(table: pa.Table, info: dict[str, Any], path: Path, episode: int) -> np.ndarray:
    """Seconds from the first frame: the timestamp column, else frame_index / fps."""
    name = next((c for c in ("timestamp", "frame_index") if c in table.column_names), None)
    if name is None:
        raise InputError(f"{path}: neither a 'timestamp' nor a 'frame_index' column")
    column = table.column(name)
    if not (pa.types.is_floating(column.type) or pa.types.is_integer(column.type)):
        raise InputError(f"{path}: column {name}: expected numbers (seconds, or frames), got "
                         f"{column.type}")
    t = column.to_numpy().astype(float)
    if name == "frame_index":
        t = t / float(info["fps"])
    if not np.all(np.isfinite(t)):
        raise InputError(f"{path}: episode {episode}: frame {np.flatnonzero(~np.isfinite(t))[0]}"
                         ": timestamp is not a number")
    step = np.diff(t)
    if np.any(step <= 0):
        raise InputError(f"{path}: episode {episode}: frame {np.flatnonzero(step <= 0)[0] + 1}:"
                         " timestamp does not increase")
    return t - t[0]


def _degrees(values: np.ndarray, names: list[str], spec: dict[str, Any]) -> np.ndarray:
    """Apply ``norm_mode`` / ``range_deg`` (module docstring): degrees, or the raw numbers."""
    ranges = spec.get("range_deg")
    mode = spec.get("norm_mode", None if ranges is None else "range_m100_100")
    if mode is None:
        return values
    if mode not in NORM_MODES:
        raise InputError(f"leader.recording.norm_mode: expected one of {list(NORM_MODES)}, "
                         f"got {mode!r}")
    if spec.get("units") != "deg":
        raise InputError(f"leader.recording: norm_mode = {mode!r} gives degrees: set "
                         "units = \"deg\" (converted to radians with offsets and signs)")
    if mode == "degrees":
        return values
    if ranges is None:
        raise InputError("leader.recording.norm_mode = 'range_m100_100': the file holds "
                         "-100..100 over each motor's calibrated range, which only the "
                         "calibration knows: give range_deg, per joint [min, max] in degrees")
    out = np.empty_like(values)
    for k, name in enumerate(names):
        lo, hi = _range(ranges, k, name)
        u = values[:, k] / 100.0 if "gripper" in name.lower() else (values[:, k] + 100.0) / 200
        out[:, k] = lo + u * (hi - lo)
    return out


def _range(ranges: Any, k: int, name: str) -> tuple[float, float]:
    pair = ranges.get(name) if isinstance(ranges, dict) else (
        ranges[k] if isinstance(ranges, list) and k < len(ranges) else None)
    most = math.degrees(OFFSET_MAX)
    if not (isinstance(pair, list | tuple) and len(pair) == 2 and all(
            isinstance(v, int | float) and not isinstance(v, bool) and abs(v) <= most
            for v in pair) and pair[0] != pair[1]):
        raise InputError(f"leader.recording.range_deg: joint {name}: expected [min, max] in "
                         f"degrees (two different numbers, at most {most:.0f} in size), got "
                         f"{pair!r}")
    return float(pair[0]), float(pair[1])


# -- a synthetic dataset, for tests and examples -------------------------------------------

#: Amplitude [deg], frequency [Hz] and phase [rad] of each SO-101 joint's synthetic motion.
SYNTHETIC_MOTION = ((40.0, 0.20, 0.0), (30.0, 0.25, 0.5), (35.0, 0.30, 1.0),
                    (25.0, 0.35, 1.5), (50.0, 0.15, 2.0), (20.0, 0.40, 0.0))


def synthetic_motion(t: np.ndarray, episode: int = 0) -> np.ndarray:
    """The synthetic SO-101 joint angles [deg], shape (N, 6), at times ``t`` [s].

    Smooth sinusoids, one per joint; the gripper swings 20..60 deg. Each episode is shifted
    by 5 deg on the body joints, so that episodes can be told apart.
    """
    t = np.asarray(t, float)[:, None]
    amp, freq, phase = (np.array(c) for c in zip(*SYNTHETIC_MOTION, strict=True))
    q = amp * np.sin(2 * np.pi * freq * t + phase)
    q[:, :5] += 5.0 * episode
    q[:, 5] = 40.0 + q[:, 5]
    return q


def write_synthetic(root: Path, *, version: str = "v3.0", episodes: int = 2, fps: int = 30,
                    seconds: float = 2.0) -> Path:
    """Write a small SYNTHETIC SO-101-like LeRobot dataset folder (degrees) and return it.

    ``observation.state`` is :func:`synthetic_motion` at each frame, ``action`` the same
    one frame ahead; float32, as LeRobot stores them. ``version`` is ``"v2.1"`` (a file per
    episode, ``meta/episodes.jsonl``) or ``"v3.0"`` (one file, ``meta/episodes/``). The
    folder's ``README.md`` and ``info.json`` (key ``armsync``) say that it is synthetic.
    """
    if version not in ("v2.1", "v3.0"):
        raise InputError(f"version: expected 'v2.1' or 'v3.0', got {version!r}")
    root = Path(root)
    n = int(round(seconds * fps))
    names = [f"{j}.pos" for j in SO101_JOINTS]
    vec = {"dtype": "float32", "shape": [6], "names": names}
    scalar = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64",
              "index": "int64", "task_index": "int64"}
    features: dict[str, dict[str, Any]] = {"action": dict(vec), "observation.state": dict(vec),
                **{k: {"dtype": d, "shape": [1], "names": None} for k, d in scalar.items()}}
    tables, lengths = [], []
    for ep in range(episodes):
        frame = np.arange(n)
        t = (frame / fps).astype(np.float32)
        state = synthetic_motion(frame / fps, ep).astype(np.float32)
        action = synthetic_motion((frame + 1) / fps, ep).astype(np.float32)
        tables.append(pa.table({
            "action": pa.array(list(action), pa.list_(pa.float32())),
            "observation.state": pa.array(list(state), pa.list_(pa.float32())),
            "timestamp": t, "frame_index": frame, "episode_index": np.full(n, ep),
            "index": frame + ep * n, "task_index": np.zeros(n, np.int64)}))
        lengths.append(n)
    info: dict[str, Any] = {
        "codebase_version": version, "robot_type": "so101_follower", "total_episodes": episodes,
        "total_frames": episodes * n, "total_tasks": 1, "chunks_size": 1000, "fps": fps,
        "splits": {"train": f"0:{episodes}"}, "video_path": None, "features": features,
        "armsync": {"synthetic": True, "units": "deg", "motion": "armsync.recording."
                    "lerobot.synthetic_motion"}}
    task = "synthetic smooth motion (armsync)"
    if version == "v2.1":
        info.update(total_chunks=1, total_videos=0, data_path=V2_DATA_PATH)
        for ep, table in enumerate(tables):
            _write_parquet(root / V2_DATA_PATH.format(episode_chunk=0, episode_index=ep), table)
        write_text_atomic(root / "meta" / "episodes.jsonl", "".join(
            json.dumps({"episode_index": ep, "tasks": [task], "length": n}) + "\n"
            for ep, n in enumerate(lengths)))
        write_text_atomic(root / "meta" / "tasks.jsonl",
                          json.dumps({"task_index": 0, "task": task}) + "\n")
    else:
        for feature in features.values():
            feature["fps"] = fps
        info.update(data_path=V3_DATA_PATH, data_files_size_in_mb=100,
                    video_files_size_in_mb=200)
        _write_parquet(root / V3_DATA_PATH.format(chunk_index=0, file_index=0),
                       pa.concat_tables(tables))
        start = np.concatenate([[0], np.cumsum(lengths)])
        _write_parquet(root / "meta/episodes/chunk-000/file-000.parquet", pa.table({
            "episode_index": np.arange(episodes), "tasks": [[task]] * episodes,
            "length": lengths, "data/chunk_index": np.zeros(episodes, np.int64),
            "data/file_index": np.zeros(episodes, np.int64),
            "dataset_from_index": start[:-1], "dataset_to_index": start[1:],
            "meta/episodes/chunk_index": np.zeros(episodes, np.int64),
            "meta/episodes/file_index": np.zeros(episodes, np.int64)}))
        _write_parquet(root / "meta/tasks.parquet",
                       pa.table({"task_index": [0], "task": [task]}))
    write_text_atomic(root / "meta" / "info.json", json.dumps(info, indent=4) + "\n")
    write_text_atomic(root / "README.md", f"# Synthetic SO-101 dataset (LeRobot {version})\n\n"
                      "SYNTHETIC: written by armsync.recording.lerobot.write_synthetic, not "
                      "recorded on a robot. Positions in degrees.\n")
    return root


def _write_parquet(path: Path, table: pa.Table) -> None:
    write_atomic(path, lambda f: pq.write_table(table, f))
