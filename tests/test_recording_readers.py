"""The recording readers: LeRobot dataset folders (v2.1, v3.0) and ROS JointState (MCAP,
ROS 2 bags, ROS 1 bags), written here with the real libraries' writers and read back."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from armsync.errors import InputError
from armsync.recording import lerobot, ros

BODY = list(lerobot.SO101_JOINTS[:5])


# -- LeRobot ---------------------------------------------------------------------------------

@pytest.fixture(params=["v2.1", "v3.0"])
def dataset(request: pytest.FixtureRequest, tmp_path: Path) -> Path:
    return lerobot.write_synthetic(tmp_path / "ds", version=request.param, episodes=3, fps=20,
                                   seconds=1.5)


def expected(episode: int, ahead: int = 0, fps: int = 20, n: int = 30) -> np.ndarray:
    frame = np.arange(n)
    return lerobot.synthetic_motion((frame + ahead) / fps, episode).astype(np.float32)


def test_lerobot_reads_each_episode_exactly(dataset: Path) -> None:
    for episode in range(3):
        t, q, names = lerobot.read({"path": "ds", "episode": episode}, dataset.parent)
        assert names == BODY  # the gripper left out by default
        frame_t = (np.arange(30) / 20).astype(np.float32).astype(float)
        np.testing.assert_array_equal(t, frame_t - frame_t[0])
        np.testing.assert_array_equal(q, expected(episode)[:, :5].astype(float))


def test_lerobot_picks_joints_by_name_in_the_given_order(dataset: Path) -> None:
    spec = {"path": "ds", "episode": 2, "feature": "action",
            "joints": ["gripper", "wrist_roll", "shoulder_pan"]}
    _, q, names = lerobot.read(spec, dataset.parent)
    assert names == ["gripper", "wrist_roll", "shoulder_pan"]
    np.testing.assert_array_equal(q, expected(2, ahead=1)[:, [5, 4, 0]].astype(float))


def test_the_synthetic_dataset_says_so(dataset: Path) -> None:
    info = json.loads((dataset / "meta/info.json").read_text())
    assert info["armsync"]["synthetic"] is True
    assert "SYNTHETIC" in (dataset / "README.md").read_text()
    assert info["features"]["observation.state"]["names"][0] == "shoulder_pan.pos"


def test_lerobot_v3_layout_matches_lerobot(tmp_path: Path) -> None:
    root = lerobot.write_synthetic(tmp_path / "v3", episodes=2, fps=10, seconds=1.0)
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(e["episode_index"], e["dataset_from_index"], e["dataset_to_index"])
            for e in episodes] == [(0, 0, 10), (1, 10, 20)]
    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert data.column("episode_index").to_pylist() == [0] * 10 + [1] * 10
    assert json.loads((root / "meta/info.json").read_text())["data_path"] == \
        "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"


def test_lerobot_degrees_need_units_deg(dataset: Path) -> None:
    with pytest.raises(InputError, match='units = "deg"'):
        lerobot.read({"path": "ds", "norm_mode": "degrees"}, dataset.parent)
    _, q, _ = lerobot.read({"path": "ds", "norm_mode": "degrees", "units": "deg"},
                           dataset.parent)
    np.testing.assert_array_equal(q, expected(0)[:, :5].astype(float))


def test_lerobot_normalized_range_maps_onto_range_deg(dataset: Path) -> None:
    ranges = {"shoulder_pan": [0.0, 200.0], "gripper": [10.0, 30.0]}
    spec = {"path": "ds", "joints": ["shoulder_pan", "gripper"], "range_deg": ranges,
            "units": "deg"}
    _, q, _ = lerobot.read(spec, dataset.parent)
    raw = expected(0)[:, [0, 5]].astype(float)
    np.testing.assert_allclose(q[:, 0], raw[:, 0] + 100.0, rtol=0, atol=1e-12)  # -100..100
    np.testing.assert_allclose(q[:, 1], 10.0 + raw[:, 1] / 100 * 20.0, rtol=0, atol=1e-12)
    as_list = dict(spec, range_deg=[[0.0, 200.0], [10.0, 30.0]])
    np.testing.assert_array_equal(lerobot.read(as_list, dataset.parent)[1], q)


def test_lerobot_normalized_range_without_calibration_is_refused(dataset: Path) -> None:
    with pytest.raises(InputError, match="give range_deg"):
        lerobot.read({"path": "ds", "norm_mode": "range_m100_100", "units": "deg"},
                     dataset.parent)
    with pytest.raises(InputError, match="range_deg: joint shoulder_lift"):
        lerobot.read({"path": "ds", "units": "deg", "range_deg": {"shoulder_pan": [0, 1]}},
                     dataset.parent)
    with pytest.raises(InputError, match=r"range_deg: joint shoulder_pan: .*at most 5730"):
        lerobot.read({"path": "ds", "units": "deg", "joints": ["shoulder_pan"],
                      "range_deg": {"shoulder_pan": [0, 1e300]}}, dataset.parent)


def test_lerobot_older_names(tmp_path: Path) -> None:
    root = lerobot.write_synthetic(tmp_path / "old", version="v2.1", episodes=1)
    meta = root / "meta/info.json"
    info = json.loads(meta.read_text())
    info["features"]["observation.state"]["names"] = {
        "motors": [f"main_{j}" for j in lerobot.SO101_JOINTS]}
    meta.write_text(json.dumps(info))
    _, q, names = lerobot.read({"path": "old", "joints": ["elbow_flex"]}, tmp_path)
    assert names == ["elbow_flex"]
    np.testing.assert_array_equal(q[:, 0], expected(0, n=60, fps=30)[:, 2].astype(float))


@pytest.mark.parametrize(("spec", "message"), [
    ({"path": "nothing"}, "nothing: no such file or folder"),
    ({"path": "ds/meta/info.json"}, "info.json: is a file, not a LeRobot dataset folder"),
    ({"path": "ds", "joints": ["shoulder_pan", "pan"]},
     "joints 'shoulder_pan' and 'pan' are the same element 'shoulder_pan.pos'"),
    ({"path": "ds", "joints": ["elbow_flex", "elbow_flex"]},
     "leader.recording.joints: 'elbow_flex' is named twice"),
    ({"path": "ds", "episode": 7}, "no episode 7"),
    ({"path": "ds", "episode": -1}, "leader.recording.episode"),
    ({"path": "ds", "feature": "observation.velocity"},
     "no feature 'observation.velocity'.*'action', 'episode_index'"),
    ({"path": "ds", "joints": ["elbow"]}, "no element named 'elbow'.*shoulder_pan.pos"),
    ({"path": "ds", "norm_mode": "ticks", "units": "deg"}, "norm_mode: expected one of"),
])
def test_lerobot_bad_specs(dataset: Path, spec: dict, message: str) -> None:
    with pytest.raises(InputError, match=message):
        lerobot.read(spec, dataset.parent)


def test_lerobot_bad_info(tmp_path: Path) -> None:
    root = lerobot.write_synthetic(tmp_path / "ds", version="v3.0", episodes=1)
    meta = root / "meta/info.json"
    info = json.loads(meta.read_text())
    meta.write_text(json.dumps(dict(info, codebase_version="v9.9")))
    with pytest.raises(InputError, match="codebase_version 'v9.9'"):
        lerobot.read({"path": "ds"}, tmp_path)
    meta.write_text("{not json")
    with pytest.raises(InputError, match="info.json: not valid JSON"):
        lerobot.read({"path": "ds"}, tmp_path)
    meta.unlink()
    with pytest.raises(InputError, match="info.json: missing"):
        lerobot.read({"path": "ds"}, tmp_path)


def test_lerobot_corrupt_data_file_is_named(dataset: Path) -> None:
    data = sorted((dataset / "data").glob("*/*.parquet"))[0]
    data.write_bytes(b"PAR1 this is not parquet")
    with pytest.raises(InputError, match=f"{data.name}: not a readable Parquet file"):
        lerobot.read({"path": "ds"}, dataset.parent)


def test_lerobot_row_and_column_of_a_bad_frame(tmp_path: Path) -> None:
    root = lerobot.write_synthetic(tmp_path / "ds", version="v2.1", episodes=1, fps=10,
                                   seconds=1.0)
    path = root / "data/chunk-000/episode_000000.parquet"
    table = pq.read_table(path)
    state = table.column("observation.state").to_pylist()
    state[4] = state[4][:5]
    pq.write_table(table.set_column(1, "observation.state",
                                    pa.array(state, pa.list_(pa.float32()))), path)
    with pytest.raises(InputError, match="frame 4: column observation.state has 5 values"):
        lerobot.read({"path": "ds"}, tmp_path)
    stamps = table.column("timestamp").to_numpy().copy()
    stamps[6] = stamps[5]
    pq.write_table(table.set_column(2, "timestamp", pa.array(stamps)), path)
    with pytest.raises(InputError, match="frame 6: timestamp does not increase"):
        lerobot.read({"path": "ds"}, tmp_path)


# -- ROS ---------------------------------------------------------------------------------------

JOINT_STATE_DEF = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
T0 = 1_700_000_000  # a wall-clock stamp [s], as real recordings have
#: (stamp ns after T0, names, positions): name order changes, message 3 lacks j1.
MESSAGES = [
    (0, ["j0", "j1", "j2"], [0.1, 0.2, 0.3]),
    (10_000_000, ["j2", "j0", "j1"], [1.3, 1.1, 1.2]),
    (20_000_001, ["j1", "j2", "j0", "extra"], [2.2, 2.3, 2.1, 9.0]),
    (30_000_000, ["j0", "j2"], [3.1, 3.3]),
]
WANT_T = np.array([0, 10_000_000, 20_000_001, 30_000_000]) * 1e-9
WANT_Q = np.array([[0.1, 0.2, 0.3], [1.1, 1.2, 1.3], [2.1, 2.2, 2.3], [3.1, np.nan, 3.3]])


def write_mcap(path: Path, messages: list = MESSAGES, topic: str = "/joint_states",
               extra_topics: dict[str, str] | None = None) -> Path:
    from mcap_ros2.writer import Writer

    with path.open("wb") as f:
        writer = Writer(f)
        schema = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        for name, kind in (extra_topics or {}).items():
            other = (writer.register_msgdef("std_msgs/msg/String", "string data")
                     if kind == "string" else schema)
            body = {"data": "hi"} if kind == "string" else {
                "header": {"stamp": {"sec": T0, "nanosec": 0}, "frame_id": ""},
                "name": ["a"], "position": [0.0], "velocity": [], "effort": []}
            writer.write_message(name, other, body, log_time=T0 * 10**9)
        for i, (ns, names, pos) in enumerate(messages):
            sec, nsec = (T0 + ns // 10**9, ns % 10**9) if ns >= 0 else (0, 0)
            msg = {"header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": ""},
                   "name": names, "position": pos, "velocity": [], "effort": []}
            writer.write_message(topic, schema, msg, log_time=T0 * 10**9 + 5_000_000 * i,
                                 sequence=i)
        writer.finish()
    return path


def write_bag(path: Path, ros1: bool = False, storage: str = "sqlite3",
              extra_string_topic: bool = False) -> Path:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    js = store.types["sensor_msgs/msg/JointState"]
    header, time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    string = store.types["std_msgs/msg/String"]
    if ros1:
        from rosbags.rosbag1 import Writer as Writer1
        writer, serialize = Writer1(path), store.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer(path, version=9, storage_plugin=plugin), store.serialize_cdr
    with writer:
        conn = writer.add_connection("/arm/joint_states", js.__msgtype__, typestore=store)
        if extra_string_topic:
            text = writer.add_connection("/chatter", string.__msgtype__, typestore=store)
            writer.write(text, T0 * 10**9, serialize(string(data="hi"), string.__msgtype__))
        for ns, names, pos in MESSAGES:
            stamp = time(sec=T0 + ns // 10**9, nanosec=ns % 10**9)
            head = header(seq=0, stamp=stamp, frame_id="") if ros1 else \
                header(stamp=stamp, frame_id="")
            msg = js(header=head, name=names, position=np.array(pos),
                     velocity=np.zeros(0), effort=np.zeros(0))
            writer.write(conn, T0 * 10**9 + ns, serialize(msg, js.__msgtype__))
    return path


def check(t: np.ndarray, q: np.ndarray, names: list[str]) -> None:
    assert names == ["j0", "j1", "j2"]
    np.testing.assert_array_equal(t, WANT_T)
    np.testing.assert_array_equal(q, WANT_Q)  # NaN where message 3 lacks j1


def test_mcap_joint_states(tmp_path: Path) -> None:
    write_mcap(tmp_path / "run.mcap")
    check(*ros.read({"path": "run.mcap", "joints": ["j0", "j1", "j2"]}, tmp_path))
    t, q, names = ros.read({"path": "run.mcap", "joints": ["j2", "j0"]}, tmp_path)
    assert names == ["j2", "j0"]
    np.testing.assert_array_equal(q, WANT_Q[:, [2, 0]])


@pytest.mark.parametrize(("ros1", "storage"), [(False, "sqlite3"), (False, "mcap"),
                                               (True, "")])
def test_bags(tmp_path: Path, ros1: bool, storage: str) -> None:
    name = "run.bag" if ros1 else "run_bag"
    write_bag(tmp_path / name, ros1=ros1, storage=storage, extra_string_topic=True)
    check(*ros.read({"path": name}, tmp_path))  # the only JointState topic, first names


def test_zero_stamps_fall_back_to_log_time_and_equal_stamps_merge(tmp_path: Path) -> None:
    messages = [(-1, ["j0"], [1.0]), (-1, ["j0"], [2.0]),
                (10**9, ["j0"], [3.0]), (10**9, ["j0", "j1"], [4.0, 5.0])]
    write_mcap(tmp_path / "m.mcap", messages)
    t, q, _ = ros.read({"path": "m.mcap", "joints": ["j0", "j1"]}, tmp_path)
    # log times T0 + 0, 5, 10, 15 ms; stamps zero for the first two: their log times
    np.testing.assert_array_equal(t, [0.0, 0.005, (T0 * 10**9 + 10**9 - T0 * 10**9) * 1e-9])
    np.testing.assert_array_equal(q, [[1.0, np.nan], [2.0, np.nan], [3.0, 5.0]])


def test_ros_topic_errors(tmp_path: Path) -> None:
    write_mcap(tmp_path / "two.mcap", extra_topics={"/other_states": "js", "/chatter": "string"})
    with pytest.raises(InputError, match=r"2 JointState topics \['/joint_states', "
                       r"'/other_states'\]"):
        ros.read({"path": "two.mcap"}, tmp_path)
    with pytest.raises(InputError, match="no topic '/nope'.*'/chatter'"):
        ros.read({"path": "two.mcap", "topic": "/nope"}, tmp_path)
    with pytest.raises(InputError, match="topic '/chatter' is std_msgs/msg/String"):
        ros.read({"path": "two.mcap", "topic": "/chatter"}, tmp_path)
    write_bag(tmp_path / "bag", extra_string_topic=True)
    with pytest.raises(InputError, match="bag: topic '/chatter' is std_msgs/msg/String"):
        ros.read({"path": "bag", "topic": "/chatter"}, tmp_path)


def test_ros_joint_in_no_message(tmp_path: Path) -> None:
    write_mcap(tmp_path / "run.mcap")
    with pytest.raises(InputError, match=r"run.mcap: no message has joint\(s\) \['wrist'\]"):
        ros.read({"path": "run.mcap", "joints": ["j0", "wrist"]}, tmp_path)


def test_ros_names_and_positions_disagree(tmp_path: Path) -> None:
    write_mcap(tmp_path / "bad.mcap", [MESSAGES[0], (10**7, ["j0", "j1"], [1.0])])
    with pytest.raises(InputError, match="message 1: 2 names but 1 positions"):
        ros.read({"path": "bad.mcap"}, tmp_path)


def test_ros_corrupt_files(tmp_path: Path) -> None:
    (tmp_path / "junk.mcap").write_bytes(b"this is not an mcap file")
    with pytest.raises(InputError, match="junk.mcap: not a readable MCAP file"):
        ros.read({"path": "junk.mcap"}, tmp_path)
    good = write_mcap(tmp_path / "good.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(good[: len(good) // 2])
    with pytest.raises(InputError, match="cut.mcap: not a readable MCAP file"):
        ros.read({"path": "cut.mcap"}, tmp_path)
    (tmp_path / "junk.bag").write_bytes(b"not a bag")
    with pytest.raises(InputError, match="junk.bag: not a readable ROS bag"):
        ros.read({"path": "junk.bag"}, tmp_path)
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder/metadata.yaml").write_text("garbage")
    with pytest.raises(InputError, match="folder: not a readable ROS bag"):
        ros.read({"path": "folder"}, tmp_path)
    with pytest.raises(InputError, match="absent.mcap: no such file"):
        ros.read({"path": "absent.mcap"}, tmp_path)


def test_ros_missing_extra_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write_mcap(tmp_path / "run.mcap")
    write_bag(tmp_path / "bag")
    monkeypatch.setitem(sys.modules, "mcap_ros2.decoder", None)  # as if not installed
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(InputError, match=r"pip install 'armsync\[ros\]'"):
        ros.read({"path": "run.mcap"}, tmp_path)
    with pytest.raises(InputError, match=r"pip install 'armsync\[ros\]'"):
        ros.read({"path": "bag"}, tmp_path)
