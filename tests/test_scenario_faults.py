"""Silent wrong results and wrong refusals of scenarios and ``armsync teleop`` (issue 29)."""

from __future__ import annotations

import json
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import armsync.config.scenario
from armsync.cli import main
from armsync.config.files import ScenarioError, from_dict, resolve
from armsync.recording.lerobot import write_synthetic
from armsync.results.timeseries import read_timeseries

#: The paper's leader recording: the first 2 s, at 100 Hz (docs/teleoperation.md).
STRIDE = 10
SAMPLES = 201


def _paper_rows() -> np.ndarray:
    text = resources.files("armsync.scenarios").joinpath("data/paper-leader.csv").read_text()
    return np.loadtxt(text.splitlines(), delimiter=",", comments="#",
                      skiprows=5)[:STRIDE * (SAMPLES - 1) + 1:STRIDE]


def _write(path: Path, rows: np.ndarray, degrees: bool = True) -> Path:
    q = np.degrees(rows[:, 1:]) if degrees else rows[:, 1:]
    np.savetxt(path, np.column_stack([rows[:, 0], q]), fmt="%.6f", delimiter=",",
               header="# 100 Hz\ntime,shoulder,elbow", comments="")
    return path


@pytest.fixture(scope="module")
def leader_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``leader.csv`` of docs/teleoperation.md: 100 Hz, degrees, columns time, shoulder, elbow."""
    return _write(tmp_path_factory.mktemp("rec") / "leader.csv", _paper_rows())


def _teleop(csv: Path, out: Path, *extra: str, units: str | None = "deg") -> list[str]:
    args = ["teleop", str(csv), "--leader", "paper", "--follower", "paper", "--time-column",
            "time", "--out", str(out), *extra]
    return args + (["--units", units] if units else [])


# -- item 4: reach of the mapped recording, a singularity crossed between samples ----------
def test_teleop_refuses_a_mapped_recording_outside_the_follower_workspace(
        leader_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(_teleop(leader_csv, tmp_path / "o", "--set", "mapping.offset=[10.0,10.0]"))
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "mapping.offset" in err and "t = 0 s" in err and "workspace" in err
    assert not (tmp_path / "o" / "timeseries.csv").exists()


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_singularity_crossed_between_two_samples_stops_the_run_as_singular(
        leader_csv: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str], backend: str) -> None:
    """Without the reach check, the follower's elbow passes q2 = 0 between two ticks."""
    monkeypatch.setattr(armsync.config.scenario, "check_mapped_recording", lambda sc: None,
                        raising=False)
    out = tmp_path / "o"
    rc = main(_teleop(leader_csv, out, "--set", "mapping.offset=[10.0,10.0]", "--set",
                      f'simulation.backend="{backend}"'))
    printed = capsys.readouterr().out
    assert rc == 3, printed
    assert "singular" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "singular"
    assert metrics["failure"]["arm"] == "follower"
    assert "changed sign" in metrics["failure"]["reason"]
    t, sig = read_timeseries(out / "timeseries.csv")
    assert t.size > 1 and t[-1] < 2.0  # the samples up to the crossing are kept
    assert np.min(np.abs(np.sin(sig["q"][:, 1]))) > 1e-3  # no sample near q2 = 0


# -- item 5: a planar leader in degrees read as radians ----------------------------------
def test_a_planar_recording_in_degrees_read_as_radians_is_refused_with_the_units_hint(
        leader_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(_teleop(leader_csv, tmp_path / "o", units=None))
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "--units deg" in err and "'shoulder'" in err and "leader.recording" in err


def test_a_planar_recording_faster_than_the_stated_bound_is_refused(tmp_path: Path) -> None:
    rows = _paper_rows()
    rows[100:, 2] += 0.5  # a 0.5 rad step of the elbow in one 10 ms period: 25 rad/s
    raw = resolve("paper-recorded")
    raw["leader"]["recording"] = {**raw["leader"]["recording"], "units": "rad",
                                  "path": str(_write(tmp_path / "r.csv", rows, False)),
                                  "time_column": "time",
                                  "joint_columns": ["shoulder", "elbow"]}
    with pytest.raises(ScenarioError, match=r"'elbow'.* rad/s, more than") as exc:
        from_dict(raw)
    assert "t = 0.99 s" in str(exc.value)


# -- item 24: every option applied, then validated once ----------------------------------
@pytest.mark.parametrize("item", ['follower_control.law="adaptive"',
                                  'follower_control.velocity_source="finite-difference"',
                                  "sensors.noise_std=1e-6"])
def test_set_items_that_need_the_sampled_mode_given_by_option(item: str, tmp_path: Path) -> None:
    assert main(["run", "paper", "--mode", "sampled", "--set", item, "--t-end", "0.01",
                 "--out", str(tmp_path / "o"), "--quiet"]) == 0


def test_a_bad_field_set_by_an_option_is_named_with_the_option(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["run", "paper", "--mode", "continuous", "--set", 'follower_control.law="adaptive"',
               "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "needs simulation.mode = 'sampled'" in err
    assert main(["run", "paper", "--t-end", "1", "--rate", "1.5", "--out",
                 str(tmp_path / "p"), "--quiet"]) == 2
    assert "(set by --t-end and --rate on the command line)" in capsys.readouterr().err


# -- item 25: --set leader.recording.* before the recording is read -----------------------
def test_teleop_norm_mode_range_with_range_deg_set(tmp_path: Path) -> None:
    ds = write_synthetic(tmp_path / "ds", version="v2.1", episodes=1, fps=50, seconds=0.5)
    ranges = ",".join(["[-100,100]"] * 5)  # the identity: the synthetic data are degrees
    assert main(["teleop", str(ds), "--leader", "so101", "--follower", "ur5", "--norm-mode",
                 "range_m100_100", "--units", "deg", "--set",
                 f"leader.recording.range_deg=[{ranges}]", "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0


# -- item 26: a gap in the stamps, without NaN rows ---------------------------------------
def test_a_gap_in_the_stamps_is_reported_and_gives_safe_mode(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows = _paper_rows()
    rows = np.concatenate([rows[:51], rows[100:]])  # no sample in (0.5, 1.0) s
    csv = _write(tmp_path / "gap.csv", rows)
    out = tmp_path / "o"
    assert main(_teleop(csv, out)) == 0
    printed = capsys.readouterr().out
    before = printed.split("teleop-paper-to-paper:")[0]
    assert "no leader sample for 0.5 s after t = 0.5 s" in before, printed
    timeout = tomllib.loads((out / "scenario.toml").read_text())["safety"]["leader_timeout_s"]
    assert f"longer than safety.leader_timeout_s = {timeout:g} s" in before
    hw = json.loads((out / "metrics.json").read_text())["hardware"]
    events = {e["event"]: e for e in hw["events"]}
    assert events["leader-gap"]["t_s"] == pytest.approx(0.5)
    assert events["leader-gap"]["duration_s"] == pytest.approx(0.5)
    assert 0.5 < events["safe-mode"]["t_s"] <= 0.5 + timeout + 1e-3  # the next tick
    after = printed.split("teleop-paper-to-paper:")[1]  # the summary names both (not plain ok)
    assert "WARNING: leader-gap at t = 0.5 s" in after and "WARNING: safe-mode at t = " in after


# -- item 27: the mapping's shapes, the printed offset -------------------------------------
def test_a_3x3_rotation_for_a_planar_pair_names_the_shapes() -> None:
    raw = resolve("paper")
    raw["mapping"] = {"rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}
    with pytest.raises(ScenarioError, match=r"mapping\.rotation: .*2x2.*planar.*\(3, 3\)"):
        from_dict(raw)


def test_a_2x2_rotation_matrix_is_the_yaw() -> None:
    c, s = np.cos(0.3), np.sin(0.3)
    raw = resolve("paper")
    raw["mapping"] = {"rotation": [[c, -s], [s, c]]}
    assert from_dict(raw).workspace_map.yaw == pytest.approx(0.3, abs=1e-12)
    raw["mapping"] = {"rotation": [[1.0, 0.1], [0.0, 1.0]]}
    with pytest.raises(ScenarioError, match="mapping.rotation: .*not a rotation"):
        from_dict(raw)


def test_teleop_prints_the_offset_vector(leader_csv: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main(_teleop(leader_csv, tmp_path / "o", "--set", "mapping.offset=[0.5,0.5]",
                        "--set", "mapping.scale=1.0", "--t-end", "0.01")) == 0
    assert "offset [0.5, 0.5] m" in capsys.readouterr().out


# -- item 28: a null-space posture outside the follower's range ---------------------------
def test_a_nullspace_posture_outside_the_joint_range_is_refused() -> None:
    raw = resolve("ur5-to-panda")
    fc = raw["follower_control"]
    fc["nullspace"] = {**fc.get("nullspace", {}), "posture": [100.0, 0, 0, -1.5, 0, 1.5, 0.7]}
    with pytest.raises(ScenarioError, match=r"follower_control\.nullspace\.posture: joint 1"):
        from_dict(raw)
