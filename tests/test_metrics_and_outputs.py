"""Metric definitions on synthetic signals, output files, and the command line."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.analysis.metrics import compute_metrics, settling_time
from armsync.cli import main
from armsync.config import Scenario
from armsync.outputs.run_dir import save_result
from armsync.results.result import SIGNALS, Failure, Result
from tests.conftest import with_sim


def synthetic(sc: armsync.Scenario, t_end: float = 30.0, failure: Failure | None = None
              ) -> Result:
    """A result whose only non-zero error is x - x_m = (a(t), 0), a(t) = 0.1 exp(-t/5)."""
    t = np.arange(int(round(t_end * 1000)) + 1) / 1000.0
    sig = {name: np.zeros((t.size, 2)) for name in SIGNALS}
    sig["x"][:, 0] = 0.1 * np.exp(-t / 5.0)
    sig["x_v"][:, 0] = sig["x"][:, 0]  # coordination error zero
    sig["dx"][:, 0] = -0.02 * np.exp(-t / 5.0)
    sig["dx_v"][:, 0] = sig["dx"][:, 0]
    sig["tau"][:, 1] = -np.sin(t)
    status = "ok" if failure is None else "diverged"
    return Result(sc, t, sig, status, failure, 1.5)  # type: ignore[arg-type]


def test_metric_definitions_on_a_known_signal(paper: armsync.Scenario) -> None:
    m = compute_metrics(synthetic(paper))
    sync = m["errors"]["sync"]["position"]
    assert sync["peak"] == pytest.approx(0.1 * np.exp(-1.0))  # at t = 5 s
    tw = np.arange(5000, 25001) / 1000.0
    assert sync["rms"] == pytest.approx(np.sqrt(np.mean((0.1 * np.exp(-tw / 5)) ** 2)))
    assert sync["at_25"] == pytest.approx(0.1 * np.exp(-5.0))
    assert sync["at_end"] == pytest.approx(0.1 * np.exp(-6.0))
    assert m["errors"]["coordination"]["position"]["peak"] == 0.0
    assert m["errors"]["sync"]["velocity"]["peak"] == pytest.approx(0.02 * np.exp(-1.0))
    # 0.1 exp(-t/5) < 0.01 from t = 5 ln 10 = 11.513 s on, < 1 mm from 5 ln 100 = 23.026 s
    assert m["settling_time_s"]["1cm"] == pytest.approx(5 * np.log(10), abs=1e-3)
    assert m["settling_time_s"]["1mm"] == pytest.approx(5 * np.log(100), abs=1e-3)
    assert m["max_abs_joint_torque_Nm"]["follower"] == [0.0, pytest.approx(1.0, abs=1e-6)]
    assert m["window_s"] == [5.0, 25.0] and m["wall_time_s"] == 1.5


def test_metrics_of_a_stopped_run_are_clipped(paper: armsync.Scenario) -> None:
    fail = Failure("follower", 12.3456, "non-finite state")
    m = compute_metrics(synthetic(paper, t_end=12.345, failure=fail))
    assert m["status"] == "diverged" and m["t_end_s"] == 12.3456
    assert m["failure"] == {"arm": "follower", "t_s": 12.3456, "reason": "non-finite state"}
    sync = m["errors"]["sync"]["position"]
    tw = np.arange(5000, 12346) / 1000.0
    assert sync["rms"] == pytest.approx(np.sqrt(np.mean((0.1 * np.exp(-tw / 5)) ** 2)))
    assert sync["at_25"] is None
    assert sync["at_end"] == pytest.approx(0.1 * np.exp(-12.345 / 5))


def test_settling_time_edge_cases() -> None:
    t = np.arange(5.0)
    assert settling_time(t, np.array([0.0, 0.0, 0.0, 0.0, 0.0]), 1.0) == 0.0
    assert settling_time(t, np.array([2.0, 0.5, 2.0, 0.5, 0.5]), 1.0) == 3.0
    assert settling_time(t, np.array([0.5, 0.5, 0.5, 0.5, 1.0]), 1.0) is None


def test_run_command_writes_all_outputs(tmp_path: Path, paper: armsync.Scenario) -> None:
    scen = tmp_path / "short.toml"
    scen.write_text('base = "paper"\nname = "short"\n[simulation]\nt_end = 2.0\n')
    out = tmp_path / "out"
    assert main(["run", str(scen), "--out", str(out), "--quiet"]) == 0
    assert {p.name for p in out.iterdir()} == {"figure2.png", "timeseries.csv", "metrics.json",
                                               "scenario.toml", "versions.json",
                                               "command.json", ".armsync-manifest.json"}
    m = json.loads((out / "metrics.json").read_text())
    assert set(m) == {"scenario", "status", "t_end_s", "failure", "window_s", "errors",
                      "settling_time_s", "max_abs_joint_torque_Nm", "torque_rating_Nm",
                      "torque_rating_exceeded", "wall_time_s"}
    assert m["scenario"] == "short" and m["status"] == "ok"
    with (out / "timeseries.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2001 and float(rows[-1]["t [s]"]) == 2.0
    for col in ("x_m_1 [m]", "dx_m_2 [m/s]", "x_v_1 [m]", "dx_v_2 [m/s]", "x_1 [m]",
                "dx_2 [m/s]", "z_1 [m s]", "s_2 [m/s]", "q_m_1 [rad]", "dq_m_2 [rad/s]",
                "q_v_2 [rad]", "q_1 [rad]", "tau_m_1 [N m]", "tau_2 [N m]"):
        assert col in rows[0]
    assert float(rows[0]["x_v_1 [m]"]) == 0.9 and float(rows[0]["x_m_2 [m]"]) == 0.2
    assert (out / "figure2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the written scenario reproduces the run
    assert armsync.load_scenario(out / "scenario.toml").simulation.t_end == 2.0


def test_stopped_run_writes_outputs_and_exits_3(tmp_path: Path) -> None:
    scen = tmp_path / "bad.toml"
    scen.write_text('base = "paper"\nname = "through-base"\n[initial]\nx_m = [-0.2, -0.2]\n'
                    '[simulation]\nt_end = 3.0\n')
    out = tmp_path / "out"
    assert main(["run", str(scen), "--out", str(out), "--quiet"]) == 3
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "singular" and m["failure"]["arm"] == "leader"
    assert (out / "figure2.png").exists() and (out / "timeseries.csv").exists()


def test_user_errors_exit_2_with_the_field_named(tmp_path: Path) -> None:
    scen = tmp_path / "bad.toml"
    scen.write_text('base = "paper"\n[follower_control]\nK_p = [[1.0, 2.0], [3.0, 1.0]]\n')
    proc = subprocess.run([sys.executable, "-m", "armsync.cli", "run", str(scen), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert "follower_control.K_p" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()  # rejected before anything ran


def test_scenarios_command_lists_and_shows(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    listing = capsys.readouterr().out
    assert "paper-approx-model" in listing and "paper-torque-drive" in listing
    assert main(["scenarios", "--show", "paper", "--as-written"]) == 0
    assert "GUESS" in capsys.readouterr().out  # the built-in file with its comments


@pytest.mark.parametrize("name", ["paper", "paper-realistic", "z1-to-ur5"])
def test_scenarios_show_prints_a_complete_file_that_round_trips(
        name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import tomllib

    from armsync.config.files import load_scenario, to_toml

    assert main(["scenarios", "--show", name]) == 0
    text = capsys.readouterr().out
    for table in ("leader", "follower", "path", "leader_control", "virtual",
                  "follower_control", "initial", "simulation", "plant", "sensors",
                  "actuators", "safety"):
        assert f"[{table}]" in text, table
    (tmp_path / "s.toml").write_text(text)
    assert to_toml(load_scenario(tmp_path / "s.toml")) == to_toml(load_scenario(name))
    assert "base" not in tomllib.loads(text)


def test_mode_override_from_the_command_line(tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text('base = "paper"\n[simulation]\nt_end = 0.5\n')
    assert main(["run", str(scen), "--mode", "sampled", "--rate", "500", "--out",
                 str(tmp_path / "o"), "--quiet"]) == 0
    text = (tmp_path / "o" / "scenario.toml").read_text()
    assert 'mode = "sampled"' in text and "sample_rate_hz = 500.0" in text


def test_atomic_write_leaves_no_partial_file(tmp_path: Path) -> None:
    from armsync.atomic import write_atomic

    target = tmp_path / "f.txt"
    target.write_text("old")

    def broken(f: object) -> None:
        f.write(b"partial")  # type: ignore[attr-defined]
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        write_atomic(target, broken)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_short_sampled_run_metrics_match_saved_file(tmp_path: Path,
                                                    paper: armsync.Scenario) -> None:
    r = armsync.simulate(with_sim(paper, t_end=1.0, mode="sampled"))
    save_result(r, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(compute_metrics(r)))


def test_progress_bar_and_summary_and_quiet(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import armsync.engines.progress

    monkeypatch.setattr(armsync.engines.progress, "DELAY_S", 0.0)  # show the bar at once
    argv = ["run", "paper", "--mode", "sampled", "--t-end", "6", "--out"]
    assert main([*argv, str(tmp_path / "a")]) == 0
    out, err = capsys.readouterr()
    assert "/6.00 s simulated" in err  # the bar was shown on stderr
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
    sync = metrics["errors"]["sync"]["position"]
    assert f"{sync['peak']:.3e}" in out and f"{sync['at_end']:.3e}" in out
    assert f"files in {tmp_path / 'a'}/" in out and "command.json" in out
    assert len(out.splitlines()) <= 24  # one screen
    assert main([*argv, str(tmp_path / "b"), "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")


@pytest.mark.parametrize("mode, plant, steady", [
    ("continuous", None, True),
    ("sampled", None, False),      # the compiled sampled loop reports only its end
    ("sampled", "ode", False),     # the compiled realistic loop too
    ("sampled", "mujoco", True),   # the realistic loop stepping MuJoCo from Python
])
def test_simulate_reports_progress_up_to_the_end(paper: Scenario, mode: str, plant: str | None,
                                                 steady: bool) -> None:
    import dataclasses

    from armsync.config.hardware import PlantSettings, SensorSettings

    sc = with_sim(paper, mode=mode, t_end=3.0)
    if plant is not None:
        sc = dataclasses.replace(sc, sensors=SensorSettings(noise_std=1e-6),
                                 plant=PlantSettings(backend=plant))
    seen: list[float] = []
    armsync.simulate(sc, progress=seen.append)
    assert seen[-1] == pytest.approx(3.0)
    assert all(b >= a for a, b in zip(seen, seen[1:], strict=False))
    assert len(seen) <= 250
    assert (len(seen) > 50) == steady  # steady reports, or one at the end
