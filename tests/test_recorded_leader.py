"""A recorded leader (issue 15, first step): reading, checks, hold timing, engines."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from armsync.analysis.metrics import compute_metrics
from armsync.cli import main
from armsync.config.files import ScenarioError, from_dict, load_scenario, resolve, to_toml
from armsync.engines import engine_name
from armsync.engines.simulator import simulate
from armsync.errors import InputError
from armsync.recording.hold import hold_on_grid, leader_arrays

DATA = Path(__file__).resolve().parents[1] / "src" / "armsync" / "scenarios" / "data"
#: Metrics of paper-recorded against paper --mode sampled (the issue's bar).
PAPER_RTOL = 0.01
#: The jittered 100 Hz recording in degrees with dropped rows against paper-recorded:
#: measured 0.7 % at most (estimate at the end), 0.05 % on the rms values.
JITTER_RTOL = 0.02
METRICS = [(k, s) for k in ("sync", "estimate", "coordination") for s in ("rms", "at_end")]


def _paper_recording() -> np.ndarray:
    return np.loadtxt(DATA / "paper-leader.csv", delimiter=",", comments="#", skiprows=5)


def _scenario(tmp: Path, csv: str, rec: str = "", extra: str = "", name: str = "sc.toml"
              ) -> Path:
    (tmp / "leader.csv").write_text(csv)
    path = tmp / name
    cols = "" if "joint_columns" in rec else 'joint_columns = ["q1", "q2"]'
    path.write_text(f'name = "rec"\nbase = "paper-recorded"\n[leader.recording]\n'
                    f'path = "leader.csv"\n{cols}\n{rec}\n{extra}\n')
    return path


def _short_csv(rows: int = 2001, step: int = 1) -> str:
    d = _paper_recording()[:rows:step]
    return "t,q1,q2\n" + "".join(f"{t:.3f},{a:.17g},{b:.17g}\n" for t, a, b in d)


def _error(path: Path) -> str:
    with pytest.raises(InputError) as info:
        load_scenario(path)
    return str(info.value)


# -- reading and checks --------------------------------------------------------------------

def test_non_monotonic_stamps_name_file_row_and_column(tmp_path: Path) -> None:
    msg = _error(_scenario(tmp_path, "# made by hand\nt,q1,q2\n0,-0.9,2.4\n0.002,-0.9,2.4\n"
                                     "0.001,-0.9,2.4\n"))
    assert "leader.csv" in msg and "row 3 (line 5)" in msg and "time column" in msg
    assert "is before" in msg


def test_duplicate_stamps_are_refused(tmp_path: Path) -> None:
    msg = _error(_scenario(tmp_path, "t,q1,q2\n0,-0.9,2.4\n0.001,-0.9,2.4\n0.001,-0.9,2.4\n"))
    assert "row 3 (line 4)" in msg and "repeats" in msg


def test_unknown_column_is_named_with_the_files_columns(tmp_path: Path) -> None:
    msg = _error(_scenario(tmp_path, "t,q1,q3\n0,-0.9,2.4\n0.001,-0.9,2.4\n"))
    assert "column 'q2'" in msg and "'q3'" in msg and "leader.csv" in msg


def test_wrong_joint_count_is_refused(tmp_path: Path) -> None:
    msg = _error(_scenario(tmp_path, "t,q1,q2,q3\n0,-0.9,2.4,0\n0.001,-0.9,2.4,0\n",
                           rec='joint_columns = ["q1", "q2", "q3"]'))
    assert "joint_columns" in msg and "3 columns" in msg and "2 joints" in msg


def test_non_numeric_cell_names_row_and_column(tmp_path: Path) -> None:
    msg = _error(_scenario(tmp_path, "t,q1,q2\n0,-0.9,2.4\n0.001,-0.9,abc\n"))
    assert "row 2 (line 3)" in msg and "column 'q2'" in msg and "'abc' is not a number" in msg


def test_values_beyond_the_joint_limits_are_refused(tmp_path: Path) -> None:
    csv = "t,q1,q2\n0,-0.9,2.4\n0.1,-0.9,2.4\n0.2,-0.9,2.5\n"  # 1 rad/s at most
    path = _scenario(tmp_path, csv, extra="[leader]\nq2_max = 2.45")
    msg = _error(path)
    assert "row 3 (line 4)" in msg and "column 'q2'" in msg and "joint limits" in msg
    ok = _scenario(tmp_path, csv, rec="joint_limit_tolerance = 0.1",
                   extra="[leader]\nq2_max = 2.45", name="ok.toml")
    assert load_scenario(ok).recording.data.q[2, 1] == pytest.approx(2.5)


def test_first_sample_must_be_complete_and_continuous_mode_is_refused(tmp_path: Path) -> None:
    msg = _error(_scenario(tmp_path, "t,q1,q2\n0,,2.4\n0.001,-0.9,2.4\n"))
    assert "row 1 (line 2)" in msg and "first sample" in msg
    path = _scenario(tmp_path, _short_csv(), extra='[simulation]\nmode = "continuous"',
                     name="c.toml")
    assert "simulation.mode" in _error(path)


def test_a_bad_recording_is_exit_2_on_the_command_line(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    path = _scenario(tmp_path, "t,q1,q2\n0,-0.9,2.4\n0.001,-0.9,x\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "leader.csv" in err and "row 2" in err and "column 'q2'" in err


def test_degrees_and_radians_give_the_same_leader(tmp_path: Path) -> None:
    d = _paper_recording()[:501]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    rad = _scenario(tmp_path / "a", "t,q1,q2\n" + "".join(
        f"{t},{a:.17g},{b:.17g}\n" for t, a, b in d))
    deg = _scenario(tmp_path / "b", "t,q1,q2\n" + "".join(
        f"{t},{np.degrees(a):.17g},{np.degrees(b):.17g}\n" for t, a, b in d), rec='units = "deg"')
    q_rad, q_deg = load_scenario(rad).recording.data.q, load_scenario(deg).recording.data.q
    assert np.max(np.abs(q_rad - d[:, 1:])) == 0.0
    assert np.max(np.abs(q_deg - q_rad)) < 1e-14


def test_offsets_and_signs_calibrate_the_raw_values(tmp_path: Path) -> None:
    d = _paper_recording()[:501]
    off = np.array([0.3, -1.0])
    raw = -(d[:, 1:] - off)  # q = -raw + off
    path = _scenario(tmp_path, "t,q1,q2\n" + "".join(
        f"{t},{a:.17g},{b:.17g}\n" for t, (a, b) in zip(d[:, 0], raw, strict=True)),
        rec="signs = [-1, -1]\noffsets = [0.3, -1.0]")
    assert np.max(np.abs(load_scenario(path).recording.data.q - d[:, 1:])) < 1e-14
    bad = _scenario(tmp_path, _short_csv(), rec="signs = [2, 1]", name="bad.toml")
    assert "leader.recording.signs" in _error(bad)


def test_wall_clock_stamps_are_rebased_and_t_end_defaults_to_the_length(tmp_path: Path
                                                                         ) -> None:
    d = _paper_recording()[:1506]
    csv = "t,q1,q2\n" + "".join(f"{1.7e9 + t:.4f},{a:.17g},{b:.17g}\n" for t, a, b in d)
    path = tmp_path / "w.toml"
    (tmp_path / "leader.csv").write_text(csv)
    base = resolve("paper-recorded")
    raw = {**base, "leader": {**base["leader"], "recording": {
        "path": str(tmp_path / "leader.csv"), "joint_columns": ["q1", "q2"]}},
        "simulation": {k: v for k, v in base["simulation"].items() if k != "t_end"}}
    sc = from_dict(raw)
    assert sc.recording.data.t[0] == 0.0
    assert sc.recording.data.t[-1] == pytest.approx(1.505, abs=1e-4)
    assert sc.simulation.t_end == pytest.approx(1.505)  # the recording's length, on the grid
    assert path.parent == tmp_path


def test_the_scenario_file_of_a_recorded_run_loads_again(tmp_path: Path) -> None:
    sc = load_scenario(_scenario(tmp_path, _short_csv()))
    again = tmp_path / "again.toml"
    again.write_text(to_toml(sc))
    sc2 = load_scenario(again)
    assert sc2.recording is not None and sc2.recording.table() == sc.recording.table()
    assert np.array_equal(sc2.recording.data.q, sc.recording.data.q)


def test_unknown_leader_source_is_refused() -> None:
    raw = resolve("paper")
    with pytest.raises(ScenarioError, match="leader.source"):
        from_dict({**raw, "leader": {**raw["leader"], "source": "replayed"}})


# -- timing --------------------------------------------------------------------------------

def test_each_tick_sees_exactly_the_latest_passed_stamp() -> None:
    stamps = np.array([0.0, 0.0035, 0.004, 0.0071, 0.0072, 0.012])
    values = np.arange(6.0)[:, None] * np.array([[1.0, -1.0]])
    grid = np.arange(11) / 1000.0
    held, fresh = hold_on_grid(stamps, values, grid)
    # tick:      0  1  2  3  4  5  6  7  8  9  10 ms
    expected = [0, 0, 0, 0, 2, 2, 2, 2, 4, 4, 4]  # 0.004 is seen at 4 ms, 0.0071 never
    assert held[:, 0].tolist() == [float(i) for i in expected]
    assert held[:, 1].tolist() == [-float(i) for i in expected]
    assert fresh.tolist() == [True, False, False, False, True, False, False, False, True,
                              False, False]


def test_missing_rows_are_held_as_missing_and_the_truth_holds_the_last_valid() -> None:
    stamps = np.array([0.0, 0.01, 0.02, 0.03])
    values = np.array([[0.0, 0.0], [np.nan, np.nan], [2.0, 4.0], [3.0, 6.0]])
    rec, fresh = leader_arrays(stamps, values, np.array([0.0, 0.01, 0.015, 0.02]))
    assert np.isnan(rec[0, 1]).all() and fresh.tolist() == [True, True, False, True]
    assert rec[1, 1].tolist() == [0.0, 0.0] and rec[1, 3].tolist() == [2.0, 4.0]
    assert rec[2, 3].tolist() == pytest.approx([100.0, 200.0])  # (3 - 0) / 0.03 ... central


# -- the engines ---------------------------------------------------------------------------

def _metrics_of(sc: object) -> dict:
    return compute_metrics(simulate(sc))  # type: ignore[arg-type]


def test_paper_recorded_gives_the_metrics_of_paper_sampled() -> None:
    paper = load_scenario("paper")
    paper = dataclasses.replace(paper, simulation=dataclasses.replace(paper.simulation,
                                                                      mode="sampled"))
    rec = load_scenario("paper-recorded")
    assert engine_name(rec) == "sampled"
    a, b = _metrics_of(paper), _metrics_of(rec)
    assert b["status"] == "ok" and b["t_end_s"] == 30.0
    for k, s in METRICS:
        ref, got = a["errors"][k]["position"][s], b["errors"][k]["position"][s]
        assert abs(got - ref) <= PAPER_RTOL * ref, (k, s, ref, got)
    assert b["max_abs_joint_torque_Nm"]["leader"] == [None, None]  # no leader torque (NaN)


def _jittered_100hz(tmp: Path) -> Path:
    src = _paper_recording()
    rng = np.random.default_rng(1)
    t = np.clip(np.arange(3001) * 0.01 + rng.uniform(-0.002, 0.002, 3001), 0.0, 30.0)
    t[0] = 0.0
    deg = np.degrees(np.column_stack([np.interp(t, src[:, 0], src[:, j]) for j in (1, 2)]))
    deg[rng.choice(np.arange(5, 3000), 60, replace=False)] = np.nan  # dropped rows
    lines = "".join(f"{ti:.6f},{'' if np.isnan(a) else f'{a:.6f}'},"
                    f"{'nan' if np.isnan(b) else f'{b:.6f}'}\n" for ti, (a, b) in zip(t, deg,
                                                                                  strict=True))
    return _scenario(tmp, "time,q1,q2\n" + lines, rec='time_column = "time"\nunits = "deg"',
                     extra="[safety]\nleader_timeout_s = 0.05")


def test_a_jittered_100hz_recording_in_degrees_with_dropped_rows_stays_close(
        tmp_path: Path) -> None:
    sc = load_scenario(_jittered_100hz(tmp_path))
    assert sc.recording.data.missing == 60 and engine_name(sc) == "realistic"
    a, b = _metrics_of(load_scenario("paper-recorded")), _metrics_of(sc)
    assert b["status"] == "ok" and b["hardware"]["events"] == []
    assert b["hardware"]["leader_samples_missed"] > 0.85 * 30000  # 9 ticks in 10 see nothing
    for k, s in METRICS:
        ref, got = a["errors"][k]["position"][s], b["errors"][k]["position"][s]
        assert abs(got - ref) <= JITTER_RTOL * ref, (k, s, ref, got)


def test_a_gap_longer_than_the_watchdog_is_an_event(tmp_path: Path) -> None:
    d = _paper_recording()[:2001]
    keep = (d[:, 0] < 1.0) | (d[:, 0] > 1.1)
    csv = "t,q1,q2\n" + "".join(f"{t:.3f},{a:.17g},{b:.17g}\n" for t, a, b in d[keep])
    two = "[simulation]\nt_end = 2.0"  # (paper-recorded's base, paper, sets 30 s)
    res = simulate(load_scenario(_scenario(tmp_path, csv, extra=two)))
    assert res.status == "ok" and res.t[-1] == pytest.approx(2.0)
    safe, event = res.hardware["events"]  # the held sample goes stale: the watchdog's
    assert safe["event"] == "safe-mode" and 0.999 < safe["t_s"] <= 0.999 + 0.021 + 1e-9
    assert event["event"] == "leader-gap" and event["t_s"] == pytest.approx(0.999)
    assert event["duration_s"] == pytest.approx(0.102)
    # the realistic engine: missing rows there; its watchdog stops the follower (safe mode)
    nan = "t,q1,q2\n" + "".join(
        f"{t:.3f},{'nan' if 1.0 < t < 1.1 else format(a, '.17g')},{b:.17g}\n"
        for t, a, b in d)
    res = simulate(load_scenario(_scenario(tmp_path, nan, extra=two, name="nan.toml")))
    kinds = [e["event"] for e in res.hardware["events"]]
    assert kinds == ["safe-mode", "leader-gap"]
