"""Bad recordings through the paths users take (`armsync run` of a scenario whose
[leader.recording] names the file, `armsync teleop FILE`): exit status 2, a message naming
the file and the field (row, column where they apply), never a traceback.

The bad files are made here with the real writers (pyarrow, mcap + mcap-ros2-support, json).
"""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from armsync.cli import main
from armsync.errors import InputError
from armsync.recording import check_path, lerobot, load
from tests.test_recording_readers import T0, write_mcap

#: A good two-joint recording of the paper's leader at 1 kHz (50 rows).
GOOD = "t,q1,q2\n" + "".join(f"{i * 0.001:.3f},-0.9,2.4\n" for i in range(50))
#: ``armsync teleop`` of the paper's arm onto itself, run for a few ticks only.
PAPER = ["--leader", "paper", "--follower", "paper", "--t-end", "0.01"]
SO101 = ["--leader", "so101", "--follower", "ur5", "--t-end", "0.01"]


def refused(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """stderr of a command that must be refused as bad input (exit 2, no traceback)."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    assert rc == 2, err
    return err


def run_argv(tmp: Path, recording: Path, rec: str = "") -> list[str]:
    """``armsync run`` of a paper-recorded scenario whose recording is ``recording``.

    The scenario's [leader.recording] replaces the base's: it names the joints q1, q2
    unless ``rec`` does.
    """
    path = tmp / "sc.toml"
    cols = "" if "joint_columns" in rec else 'joint_columns = ["q1", "q2"]'
    path.write_text(f'name = "rec"\nbase = "paper-recorded"\n[leader.recording]\n'
                    f'path = "{recording.name}"\n{cols}\n{rec}\n')
    return ["run", str(path), "--out", str(tmp / "out")]


def teleop_argv(tmp: Path, recording: Path, arms: list[str] = PAPER,
                *extra: str) -> list[str]:
    return ["teleop", str(recording), *arms, "--out", str(tmp / "tele"), *extra]


def csv(tmp: Path, text: str | bytes, name: str = "leader.csv") -> Path:
    path = tmp / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


# -- item 6: repeated joints, refused by one check in every reader --------------------------

def test_repeated_joint_columns_are_refused_in_a_table(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = csv(tmp_path, GOOD)
    err = refused(capsys, run_argv(tmp_path, path, 'joint_columns = ["q1", "q1"]'))
    assert "leader.csv" in err and "leader.recording.joint_columns" in err
    assert "'q1' is named twice" in err
    err = refused(capsys, teleop_argv(tmp_path, path, PAPER, "--joints", "q2", "q2"))
    assert "leader.csv" in err and "'q2' is named twice" in err


def test_repeated_joints_are_refused_in_a_lerobot_dataset(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = lerobot.write_synthetic(tmp_path / "ds", episodes=1, fps=10, seconds=0.5)
    joints = ["shoulder_pan", "shoulder_lift", "elbow_flex", "shoulder_pan", "wrist_roll"]
    err = refused(capsys, teleop_argv(tmp_path, root, SO101, "--norm-mode", "degrees",
                                      "--joints", *joints))
    assert "ds" in err and "leader.recording.joints" in err
    assert "'shoulder_pan' is named twice" in err


def test_repeated_joints_are_refused_in_an_mcap_file_with_the_same_message(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_mcap(tmp_path / "arm.mcap")
    err = refused(capsys, run_argv(tmp_path, path, 'joint_columns = ["j0", "j0"]'))
    assert "arm.mcap" in err and "leader.recording.joint_columns" in err
    assert "'j0' is named twice" in err


# -- item 19: LeRobot meta/info.json and episode tables ---------------------------------------

def _edit_info(change: Callable[[dict], None]) -> Callable[[Path], None]:
    def edit(root: Path) -> None:
        meta = root / "meta/info.json"
        info = json.loads(meta.read_text())
        change(info)
        meta.write_text(json.dumps(info))
    return edit


def _state(info: dict, key: str | None, value: object) -> None:
    if key is None:
        info["features"]["observation.state"] = value
    else:
        info["features"]["observation.state"][key] = value


def _edit_episodes(change: Callable[[pa.Table], pa.Table]) -> Callable[[Path], None]:
    def edit(root: Path) -> None:
        path = root / "meta/episodes/chunk-000/file-000.parquet"
        pq.write_table(change(pq.read_table(path)), path)
    return edit


def _null_chunk(table: pa.Table) -> pa.Table:
    i = table.column_names.index("data/chunk_index")
    return table.set_column(i, "data/chunk_index", pa.array([None] * table.num_rows,
                                                            pa.int64()))


def _string_stamps(root: Path) -> None:
    path = root / lerobot.V3_DATA_PATH.format(chunk_index=0, file_index=0)
    table = pq.read_table(path)
    i = table.column_names.index("timestamp")
    stamps = [f"{v:.3f}s" for v in table.column("timestamp").to_pylist()]
    pq.write_table(table.set_column(i, "timestamp", pa.array(stamps)), path)


LEROBOT_CASES = {  # name: (layout, how to spoil it, the file named, the field named)
    "chunks_size-0": ("v2.1", _edit_info(lambda i: i.update(chunks_size=0)),
                      "info.json", "chunks_size"),
    "chunks_size-abc": ("v2.1", _edit_info(lambda i: i.update(chunks_size="abc")),
                        "info.json", "chunks_size"),
    "data_path-placeholder": ("v2.1", _edit_info(lambda i: i.update(
        data_path="data/chunk-{episode_chunk:03d}/episode_{episode:06d}.parquet")),
        "info.json", "data_path"),
    "data_path-brace": ("v3.0", _edit_info(lambda i: i.update(
        data_path="data/chunk-{chunk_index:03d/file-{file_index:03d}.parquet")),
        "info.json", "data_path"),
    "feature-list": ("v3.0", _edit_info(lambda i: _state(i, None, [6])),
                     "info.json", "features.observation.state"),
    "shape-string": ("v3.0", _edit_info(lambda i: _state(i, "shape", "6")),
                     "info.json", "features.observation.state.shape"),
    "chunk_index-missing": ("v3.0", _edit_episodes(lambda t: t.drop_columns(
        ["data/chunk_index"])), "file-000.parquet", "data/chunk_index"),
    "chunk_index-null": ("v3.0", _edit_episodes(_null_chunk), "file-000.parquet",
                         "data/chunk_index"),
    "timestamp-strings": ("v3.0", _string_stamps, "file-000.parquet", "timestamp"),
}


@pytest.mark.parametrize("case", list(LEROBOT_CASES))
def test_a_malformed_lerobot_dataset_names_its_file_and_field(
        case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    version, spoil, file, field = LEROBOT_CASES[case]
    root = lerobot.write_synthetic(tmp_path / "ds", version=version, episodes=1, fps=10,
                                   seconds=0.5)
    spoil(root)
    err = refused(capsys, teleop_argv(tmp_path, root, SO101, "--norm-mode", "degrees"))
    assert file in err and field in err and str(root) in err


# -- item 20: CSV headers ----------------------------------------------------------------------

def test_a_repeated_header_name_is_refused(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    path = csv(tmp_path, "# made by hand\nt,q1,q2,q1\n0,-0.9,2.4,1\n0.001,-0.9,2.4,1\n")
    err = refused(capsys, run_argv(tmp_path, path))
    assert "leader.csv" in err and "line 2 (the header)" in err
    assert "column 'q1' appears 2 times" in err


def test_a_latin1_header_names_the_file_and_line(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    path = csv(tmp_path, "t,q1,q\xe9\n0,-0.9,2.4\n0.001,-0.9,2.4\n".encode("latin-1"))
    err = refused(capsys, run_argv(tmp_path, path))
    assert "leader.csv" in err and "line 1" in err and "not UTF-8" in err


# -- item 21: what a recording path may be ----------------------------------------------------

def test_a_symlink_loop_is_refused_in_run(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    loop = tmp_path / "loop.csv"
    loop.symlink_to(loop)
    err = refused(capsys, run_argv(tmp_path, loop))
    assert "loop.csv" in err and "symbolic links" in err and "leader.recording.path" in err


@pytest.fixture(params=["rec.csv", "rec.mcap"])
def fifo(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Path]:
    """A FIFO named as a recording; a reader that opens it gets EOF instead of blocking."""
    path = tmp_path / request.param
    os.mkfifo(path)
    done = threading.Event()

    def release() -> None:
        while not done.wait(0.05):
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:  # no reader has it open: nothing to release
                pass

    thread = threading.Thread(target=release, daemon=True)
    thread.start()
    yield path
    done.set()
    thread.join()


def test_a_fifo_is_refused_before_it_is_opened(fifo: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    err = refused(capsys, run_argv(fifo.parent, fifo))
    assert fifo.name in err and "not a regular file (a FIFO)" in err
    assert "leader.recording.path" in err


def test_check_path_takes_files_and_folders_where_the_format_is_a_folder(
        tmp_path: Path) -> None:
    (tmp_path / "f.csv").write_text(GOOD)
    assert check_path(tmp_path / "f.csv", "csv") == tmp_path / "f.csv"
    assert check_path(tmp_path, "lerobot") == tmp_path
    with pytest.raises(InputError, match="is a folder, not a CSV file"):
        check_path(tmp_path, "csv")
    with pytest.raises(InputError, match="no such file or folder"):
        check_path(tmp_path / "none.csv", "csv")


# -- item 22: MCAP files -----------------------------------------------------------------------

def test_an_mcap_of_only_the_magic_bytes(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "magic.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    err = refused(capsys, run_argv(tmp_path, path))
    assert "magic.mcap: not a readable MCAP file" in err


def test_a_joint_state_schema_without_header(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from mcap_ros2.writer import Writer

    path = tmp_path / "bare.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        schema = writer.register_msgdef("sensor_msgs/msg/JointState",
                                        "string[] name\nfloat64[] position\n")
        for i in range(3):
            writer.write_message("/joint_states", schema, {"name": ["q1", "q2"],
                                 "position": [0.1 * i, 0.2]}, log_time=T0 * 10**9 + i)
        writer.finish()
    err = refused(capsys, run_argv(tmp_path, path))
    assert "bare.mcap" in err and "'/joint_states'" in err and "header" in err


# -- item 27: the messages ---------------------------------------------------------------------

def test_an_mcap_topic_error_is_not_wrapped(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    path = write_mcap(tmp_path / "two.mcap", extra_topics={"/other_states": "js"})
    err = refused(capsys, teleop_argv(tmp_path, path))
    assert "2 JointState topics" in err and "leader.recording.topic" in err
    assert "not a readable MCAP file" not in err and "InputError" not in err
    assert err.count("two.mcap") == 1


@pytest.mark.parametrize(("first", "step", "unit"), [
    (0, 1_000_000, "nanoseconds"),                  # ns from the start, 1 kHz
    (1_700_000_000_000_000_000, 10_000_000, "nanoseconds"),   # wall clock in ns, 100 Hz
    (1_700_000_000_000, 10, "milliseconds"),        # wall clock in ms, 100 Hz
])
def test_stamps_in_nanoseconds_are_named(first: int, step: int, unit: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = csv(tmp_path, "t,q1,q2\n" + "".join(f"{first + i * step},-0.9,2.4\n"
                                               for i in range(50)))
    for argv in (run_argv(tmp_path, path), teleop_argv(tmp_path, path)):
        err = refused(capsys, argv)
        assert "leader.csv" in err and "time column 't'" in err and unit in err
        assert "seconds" in err and "sample_rate_hz" not in err


def spec(path: Path) -> dict:
    """The [leader.recording] table of a two-joint CSV file, defaults filled in."""
    return {"path": str(path), "format": "csv", "time_column": "t",
            "joint_columns": ["q1", "q2"], "units": "rad", "offsets": [0, 0], "signs": [1, 1]}


def test_wall_clock_seconds_are_still_rebased(tmp_path: Path) -> None:
    path = csv(tmp_path, "t,q1,q2\n" + "".join(f"{T0 + i * 0.001:.3f},-0.9,2.4\n"
                                               for i in range(50)))
    rec = load(spec(path), tmp_path, 2)
    assert rec.t[0] == 0.0 and rec.duration == pytest.approx(0.049, abs=1e-6)


def test_stamps_in_messages_are_plain_numbers(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    path = csv(tmp_path, "t,q1,q2\n0,-0.9,2.4\n0.29,-0.9,2.4\n0.2,-0.9,2.4\n")
    err = refused(capsys, run_argv(tmp_path, path))
    assert "row 3 (line 4)" in err and "the stamp 0.2 is before" in err and "(0.29)" in err
    assert "np." not in err


def test_absurd_offsets_name_the_offsets(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = csv(tmp_path, GOOD)
    err = refused(capsys, run_argv(tmp_path, path, "offsets = [1e300, 0]"))
    assert "leader.recording.offsets" in err and "initial.x_m" not in err
    err = refused(capsys, teleop_argv(tmp_path, path, PAPER, "--set",
                                      "leader.recording.offsets=[1e300, 0]"))
    assert "leader.recording.offsets" in err and "initial.x_m" not in err


def test_a_header_only_csv_has_0_samples(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = csv(tmp_path, "t,q1,q2\n")
    for argv in (run_argv(tmp_path, path), teleop_argv(tmp_path, path)):
        err = refused(capsys, argv)
        assert "leader.csv" in err and "0 samples" in err and "null" not in err


def test_an_all_empty_joint_column_is_missing_samples_not_a_type(tmp_path: Path) -> None:
    path = csv(tmp_path, "t,q1,q2\n0,-0.9,\n0.001,-0.9,\n")
    with pytest.raises(InputError, match="row 1 \\(line 2\\): the first sample must be"):
        load(spec(path), tmp_path, 2)


# -- `armsync teleop` of the same files (needs /tmp/h/teleop-recording.patch in teleop.py) ----

def test_teleop_refuses_a_symlink_loop_and_a_fifo(fifo: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    loop = fifo.parent / "loop.csv"
    loop.symlink_to(loop)
    err = refused(capsys, teleop_argv(fifo.parent, loop))
    assert "loop.csv" in err and "symbolic links" in err
    err = refused(capsys, teleop_argv(fifo.parent, fifo))
    assert fifo.name in err and "not a regular file (a FIFO)" in err


def test_teleop_names_a_latin1_header_and_a_repeated_header_name(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = csv(tmp_path, "t,q1,q\xe9\n0,-0.9,2.4\n0.001,-0.9,2.4\n".encode("latin-1"))
    err = refused(capsys, teleop_argv(tmp_path, path))
    assert "leader.csv" in err and "line 1: not UTF-8" in err
    path = csv(tmp_path, "t,q1,q1\n0,-0.9,2.4\n0.001,-0.9,2.4\n")
    err = refused(capsys, teleop_argv(tmp_path, path))
    assert "leader.csv" in err and "column 'q1' appears 2 times" in err
