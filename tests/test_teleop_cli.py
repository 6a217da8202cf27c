"""``armsync teleop``: a recording onto a follower, run as ``armsync run``; side-by-side frames."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import armsync.outputs.animate_scene as anim
from armsync.cli import main
from armsync.config.files import from_dict, load_scenario, resolve
from armsync.config.mapping import reach
from armsync.config.teleop import ARM_PRESETS, PAIRS, ROLES, arm_source, sources
from armsync.engines.simulator import simulate
from armsync.outputs.animate import animate, frame_times
from armsync.outputs.animate_sides import SideScene, scene_for, side_by_side
from armsync.recording.lerobot import synthetic_motion, write_synthetic
from armsync.results.timeseries import read_timeseries

#: The recording: a sampled run of ur5-to-ur10, its q_m at 1 kHz over this long [s].
REC_T_END = 0.4
#: The CSV keeps 12 significant digits (as the run directory's time series).
CSV_TOL = 1e-9
#: The follower starts on the mapped leader: IK to 1e-12, then the fk round trip.
START_TOL = 1e-8
#: Frames read back from the side-by-side scene (on 1 kHz samples).
FPS = 10.0


def _write_recording(name: str, t_end: float, path: Path) -> np.ndarray:
    """A CSV of the leader's joints of a sampled run of ``name``; returns (t, q_m)."""
    sc = load_scenario(name)
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(
        sc.simulation, mode="sampled", t_end=t_end))
    res = simulate(sc)
    assert res.status == "ok"
    data = np.column_stack([res.t, res["q_m"]])
    cols = ",".join(f"q{j + 1}" for j in range(res["q_m"].shape[1]))
    np.savetxt(path, data, fmt="%.12g", delimiter=",", header=f"# {name} q_m\nt,{cols}",
               comments="")
    return data


@pytest.fixture(scope="module")
def ur_teleop(tmp_path_factory: pytest.TempPathFactory
              ) -> tuple[Path, np.ndarray, str]:
    """``armsync teleop`` of a ur5-to-ur10 recording: (out dir, recording, printed text)."""
    tmp = tmp_path_factory.mktemp("teleop")
    rec = _write_recording("ur5-to-ur10", REC_T_END, tmp / "ur5.csv")
    out = tmp / "out"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["teleop", str(tmp / "ur5.csv"), "--leader", "ur5", "--follower", "ur10",
                   "--out", str(out)])
    assert rc == 0
    return out, rec, buf.getvalue()


def test_presets_come_from_the_builtin_scenarios() -> None:
    for name in ARM_PRESETS:
        for role in ("leader", "follower"):
            src = arm_source(name, role)
            table = resolve(src.scenario)[src.table]
            assert (table.get("urdf") or "paper") == name, (name, role)
    for (lead, foll), scenario in PAIRS.items():
        a, b = sources(lead, foll)
        assert (a.scenario, b.scenario, a.table, b.table) == (scenario, scenario, *ROLES)


def test_teleop_writes_a_complete_scenario_with_the_reach_mapping(
        ur_teleop: tuple[Path, np.ndarray, str]) -> None:
    out, rec, _ = ur_teleop
    text = (out / "scenario.toml").read_text()
    assert text.startswith("# Written by armsync teleop") and "[path] is UNUSED" in text
    raw = tomllib.loads(text)
    assert raw["leader"]["source"] == "recorded" and raw["mapping"]["default"] == "reach"
    assert raw["leader"]["recording"]["joint_columns"] == [f"q{j}" for j in range(1, 7)]
    sc = load_scenario(out / "scenario.toml")
    base = load_scenario("ur5-to-ur10")
    assert sc.recording is not None and sc.simulation.mode == "sampled"
    assert sc.simulation.t_end == pytest.approx(REC_T_END)  # the recording's length
    for table in ("follower_control", "virtual"):
        for f in dataclasses.fields(getattr(sc, table)):
            a, b = getattr(getattr(sc, table), f.name), getattr(getattr(base, table), f.name)
            if isinstance(a, np.ndarray):
                assert np.array_equal(a, b), (table, f.name)
    x_m0 = sc.leader.fk(rec[0, 1:])
    assert np.allclose(sc.initial.x_m, x_m0, atol=CSV_TOL)
    assert np.allclose(sc.initial.x_v, x_m0, atol=CSV_TOL)
    scale = reach(sc.follower) / reach(sc.leader)
    m = sc.workspace_map
    assert np.allclose(m.scale, scale) and 1.3 < scale < 1.5  # UR10 / UR5
    home = np.asarray(base.initial.x[:3])  # the follower's home in ur5-to-ur10
    assert np.allclose(m.offset, home - scale * x_m0[:3], atol=CSV_TOL)
    assert np.allclose(sc.initial.x[:3], home) and np.allclose(sc.initial.x[3:], x_m0[3:])


def test_teleop_runs_as_armsync_run_and_the_follower_starts_on_the_mapped_leader(
        ur_teleop: tuple[Path, np.ndarray, str], tmp_path: Path) -> None:
    out, rec, printed = ur_teleop
    assert "teleop-ur5-to-ur10: ok, 0.400 s simulated (sampled)" in printed
    assert f"next: armsync report {out}" in printed and "mapping scale 1.41" in printed
    assert json.loads((out / "command.json").read_text())["argv"][1] == "teleop"
    t, sig = read_timeseries(out / "timeseries.csv")
    assert np.allclose(t, rec[:, 0]) and np.allclose(sig["q_m"], rec[:, 1:], atol=CSV_TOL)
    sc = load_scenario(out / "scenario.toml")
    target = sig["x_m"] @ sc.workspace_map.A.T + sc.workspace_map.o
    assert np.max(np.abs(sig["x"][0] - target[0])) < START_TOL
    assert np.max(np.abs(sig["x"][-1] - target[-1])) < 0.05  # 0.4 s: still converging
    again = tmp_path / "again"
    assert main(["run", str(out / "scenario.toml"), "--out", str(again), "--quiet"]) == 0
    m1, m2 = (json.loads((d / "metrics.json").read_text()) for d in (out, again))
    assert m1["errors"] == m2["errors"] and m1["status"] == m2["status"] == "ok"


def test_report_and_side_by_side_animation_work_on_the_teleop_directory(
        ur_teleop: tuple[Path, np.ndarray, str]) -> None:
    out, _, _ = ur_teleop
    assert main(["report", str(out), "--quiet"]) == 0 and (out / "report.html").is_file()
    paths = animate(out, fps=FPS, speed=1.0, max_frames=3, mp4=False)
    with Image.open(paths["gif"]) as im:
        assert im.size == (960, 480) and im.n_frames == 3


def test_side_by_side_frames_draw_the_logged_tips_in_two_3d_axes(
        ur_teleop: tuple[Path, np.ndarray, str]) -> None:
    out, _, _ = ur_teleop
    tracks = anim.load_tracks(out, lambda t0, t1: frame_times(t0, t1, fps=FPS, speed=1.0))
    scene = scene_for(tracks, 1.0)
    assert isinstance(scene, SideScene)
    scene.freeze()
    t, sig = read_timeseries(out / "timeseries.csv")
    sc = tracks.scenario
    target = sig["x_m"] @ sc.workspace_map.A.T + sc.workspace_map.o
    axes: list[Any] = list(scene.fig.axes)
    assert len(axes) == 2 and all(ax.name == "3d" for ax in axes)
    for i in (0, len(tracks.t_frames) // 2, len(tracks.t_frames) - 1):
        scene.update(i)
        row = int(np.argmin(np.abs(t - tracks.t_frames[i])))
        assert abs(t[row] - tracks.t_frames[i]) < 1e-9
        lines: list[tuple[int, Any]] = [(k, ln) for k, ax in enumerate(axes)
                                        for ln in ax.get_lines()]
        drawn = {(k, ln.get_label()): np.array(ln.get_data_3d())[:, -1] for k, ln in lines}
        assert np.allclose(drawn[(0, "leader")], sig["x_m"][row, :3], atol=CSV_TOL)
        assert np.allclose(drawn[(1, "follower")], sig["x"][row, :3], atol=CSV_TOL)
        assert np.allclose(drawn[(1, "mapped leader A x_m + o")], target[row, :3],
                           atol=CSV_TOL)
        assert (1, "leader") not in drawn and (0, "follower") not in drawn
    # each side at its own scale: the UR10 side's box is the larger
    spans = [np.ptp(np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()]), axis=1)
             for ax in axes]
    assert np.max(spans[1]) > np.max(spans[0])


def test_side_by_side_only_for_mapped_or_unlike_arms() -> None:
    for name in ("paper", "paper-recorded", "ur5-to-ur10", "z1-to-ur5"):
        assert not side_by_side(load_scenario(name)), name
    raw = resolve("paper")
    raw["mapping"] = {"scale": 2.0}
    raw["follower"] = {**raw["follower"], "a1": 2.0, "a2": 2.0}
    raw["initial"] = {**raw["initial"], "x": [1.0, 1.0]}
    raw["path"] = {**raw["path"], "x_start": [0.2, 0.2], "x_end": [0.1, -0.6]}
    assert side_by_side(from_dict(raw))
    raw = resolve("paper")
    raw["follower"] = {**raw["follower"], "a1": 2.5, "a2": 2.5}  # 5 m against 2 m
    assert side_by_side(from_dict(raw))


def test_lerobot_dataset_episode_feature_and_joints_pass_through(tmp_path: Path) -> None:
    fps = 30
    for version in ("v2.1", "v3.0"):
        root = write_synthetic(tmp_path / version, version=version, episodes=2, fps=fps)
        out = tmp_path / f"out-{version}"
        offsets = [-0.92, 2.0]  # near the paper leader's start: q2 stays far from 0 and pi
        rc = main(["teleop", str(root), "--leader", "paper", "--follower", "paper",
                   "--episode", "1", "--feature", "action", "--joints", "shoulder_lift",
                   "elbow_flex", "--set", f"leader.recording.offsets={offsets}",
                   "--t-end", "0.3", "--out", str(out), "--quiet"])
        assert rc == 0
        raw = tomllib.loads((out / "scenario.toml").read_text())["leader"]["recording"]
        assert raw["format"] == "lerobot" and raw["units"] == "deg" and raw["episode"] == 1
        t, sig = read_timeseries(out / "timeseries.csv")
        # held: the latest frame whose stamp (float32 in the file) has passed, 1 ns tolerance
        stamps = (np.arange(60) / fps).astype(np.float32).astype(float)
        frames = np.searchsorted(stamps, t + 1e-9, side="right") - 1
        # action = the motion one frame ahead
        expected = np.radians(synthetic_motion((frames + 1) / fps, 1)[:, [1, 2]]) + offsets
        assert np.allclose(sig["q_m"], expected, atol=1e-6)


def _fails(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err


def test_bad_input_exits_2_naming_the_option_or_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "two.csv"
    csv.write_text("time,a,b\n0,-0.9,2.4\n0.01,-0.9,2.41\n")
    out = tmp_path / "out"
    base = ["teleop", str(csv), "--out", str(out), "--time-column", "time"]
    err = _fails(capsys, [*base, "--leader", "ur3", "--follower", "ur5"])
    assert "--leader ur3: no such arm" in err and "ur5" in err
    err = _fails(capsys, [*base, "--leader", "paper", "--follower", "xarm7"])
    assert "--follower xarm7: no such arm" in err
    err = _fails(capsys, [*base, "--leader", "ur5", "--follower", "ur10"])
    assert "two.csv: 2 joint(s) (a, b), but --leader ur5 has 6" in err and "--joints" in err
    err = _fails(capsys, [*base, "--leader", "paper", "--follower", "ur5"])
    assert "different operational coordinates" in err and "--follower ur5" in err
    err = _fails(capsys, ["teleop", str(tmp_path / "none.csv"), "--leader", "paper",
                          "--follower", "paper", "--out", str(out)])
    assert "RECORDING" in err and "none.csv: no such file" in err
    err = _fails(capsys, ["teleop", str(csv), "--leader", "paper", "--follower", "paper",
                          "--out", str(out)])
    assert "no time column 't'" in err and "--time-column" in err
    err = _fails(capsys, [*base, "--episode", "1", "--leader", "paper", "--follower", "paper"])
    assert "--episode: only for lerobot" in err
    err = _fails(capsys, [*base, "--leader", "paper", "--follower", "paper", "--set",
                          "leader.recording.units=\"grad\""])
    assert "leader.recording.units" in err
    assert not out.exists()  # refused before anything was written
