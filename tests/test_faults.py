"""Fault injection: each case with a numeric pass criterion against the nominal run.

e_nom is the RMS sync error over [5, 25] s of the nominal paper scenario at 1 kHz.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.analysis.metrics import compute_metrics
from armsync.config import Scenario
from armsync.config.hardware import SafetySettings, SensorSettings
from armsync.live.controller import NonFiniteCommand, SyncController
from armsync.models import Planar2
from armsync.models.opspace import dls_inverse
from armsync.results.result import Result
from tests.conftest import with_sim


@pytest.fixture(scope="module")
def nominal() -> tuple[Scenario, float]:
    sc = with_sim(armsync.load_scenario("paper"), mode="sampled")
    r = armsync.simulate(sc)
    return sc, float(compute_metrics(r)["errors"]["sync"]["position"]["rms"])


def rms(r: Result) -> float:
    return float(compute_metrics(r)["errors"]["sync"]["position"]["rms"])


def test_one_nan_leader_sample_keeps_rms_within_1p1_nominal(nominal: tuple[Scenario, float]
                                                            ) -> None:
    sc, e_nom = nominal
    r = armsync.simulate(dataclasses.replace(sc, safety=SafetySettings(fault_leader_nan_s=(10.0,))))
    assert r.status == "ok" and rms(r) <= 1.1 * e_nom
    assert r.hardware["leader_samples_missed"] == 1 and not r.hardware["events"]
    assert all(np.all(np.isfinite(v)) for k, v in r.signals.items() if k != "cond_J")


def test_ten_percent_drops_keep_rms_within_2_nominal(nominal: tuple[Scenario, float]) -> None:
    sc, e_nom = nominal
    r = armsync.simulate(dataclasses.replace(sc, sensors=SensorSettings(drop_probability=0.1,
                                                                        seed=5)))
    assert r.status == "ok" and rms(r) <= 2.0 * e_nom
    assert 0.08 < r.hardware["dropped_fraction"]["leader"] < 0.12


def test_a_50ms_gap_gives_a_safe_mode_event_and_a_stop_within_0p2s(
        nominal: tuple[Scenario, float]) -> None:
    sc, _ = nominal
    sc = with_sim(dataclasses.replace(sc, safety=SafetySettings(
        fault_leader_gap_s=((10.0, 10.05),))), t_end=12.0)
    r = armsync.simulate(sc)
    events = r.hardware["events"]
    assert len(events) == 1 and events[0]["event"] == "safe-mode"
    t_ev = float(events[0]["t_s"])  # type: ignore[arg-type]
    assert 10.0 < t_ev <= 10.0 + 0.02 + 1e-3  # the stated timeout
    k = int(round((t_ev + 0.2) * 1000))
    assert np.linalg.norm(r["dq"][k]) < 1e-3  # follower speed near zero [rad/s]
    assert np.all(np.isfinite(r["tau"]))


def test_non_finite_command_is_never_sent(paper: Scenario) -> None:
    ctrl = SyncController(paper)
    ctrl.command(0.0, np.array([-0.9, 2.4]), np.array([-0.5, 2.5]), np.zeros(2))
    with pytest.raises(NonFiniteCommand, match="step 2 at t = 0.001"):
        ctrl.command(0.001, np.array([-0.9, 2.4]), np.array([np.nan, 2.5]), np.zeros(2))


def test_missing_leader_samples_hold_then_safe_mode_latched(paper: Scenario) -> None:
    ctrl = SyncController(paper)
    q_m, q, dq = np.array([-0.9, 2.4]), np.array([-0.5, 2.5]), np.array([0.1, -0.1])
    tau0 = ctrl.command(0.0, q_m, q, dq).copy()
    held = ctrl.command(0.001, None, q, dq).copy()  # held measurement: finite, same regime
    assert np.all(np.isfinite(held)) and ctrl.leader_samples_missed == 1
    for k in range(2, 40):
        tau = ctrl.command(k * 1e-3, None, q, dq)
    assert ctrl.safe_mode_since is not None and ctrl.events[0]["event"] == "safe-mode"
    expected = paper.follower.gravity(q) - paper.safety.stop_damping * dq
    assert np.allclose(tau, expected)
    tau = ctrl.command(0.05, q_m, q, dq)  # latched: a valid sample does not leave safe mode
    assert np.allclose(tau, expected)
    ctrl.reset()
    assert ctrl.safe_mode_since is None and np.allclose(ctrl.command(0.0, q_m, q, dq), tau0)


def test_dls_equals_the_inverse_away_from_singularities_and_is_bounded_near() -> None:
    J = Planar2(a1=1.2, a2=1.2).jacobian(np.array([0.3, 1.2]))
    assert np.array_equal(dls_inverse(J, 0.05), np.linalg.inv(J))
    Js = Planar2().jacobian(np.array([0.3, 1e-6]))  # stretched out: sigma_min ~ 1e-6
    thr = 0.05
    assert np.linalg.norm(dls_inverse(Js, thr), 2) <= 1.0 / (2 * np.sqrt(thr**2 - 1e-12)) + 1e-9


def test_a_path_through_a_follower_singularity_keeps_torques_finite_and_flags_it() -> None:
    sc = with_sim(armsync.load_scenario("paper-approx-model"), mode="sampled")
    sc = dataclasses.replace(sc, safety=SafetySettings(dls_threshold=0.05))
    r = armsync.simulate(sc)
    assert np.all(np.isfinite(r["tau"])) and np.all(np.isfinite(r["tau_m"]))
    assert r.hardware["dls_active_fraction"] > 0 and r.hardware["max_condition_number"] > 20


def test_leader_outside_the_follower_workspace_gives_a_bounded_target(paper: Scenario) -> None:
    small = Planar2(a1=0.6, a2=0.6)  # reach 1.2 m; the leader starts at 1.51 m
    base = dataclasses.replace(with_sim(paper, mode="sampled", t_end=4.0), follower=small,
                               initial=dataclasses.replace(paper.initial, x_m=(1.5, 0.2),
                                                           x_v=(1.5, 0.2)))
    clamped = armsync.simulate(dataclasses.replace(base, safety=SafetySettings(
        workspace_margin=0.05, dls_threshold=0.02)))
    assert clamped.status == "ok"
    assert np.max(np.linalg.norm(clamped["x"], axis=1)) <= 1.2 - 0.05  # inside the margin
    # no wind-up: the torques stay within the size gravity and the transient need
    # (measured 6.5e3 N m for joint 1, which carries both 50 kg links)
    assert np.max(np.abs(clamped["tau"])) < 1e4
    assert np.all(np.isfinite(clamped["tau"]))
    # the controller's e is taken to the clamped target: bounded by the reach
    assert np.max(np.linalg.norm(clamped["e"], axis=1)) <= 2 * 1.2


def test_unstable_gains_stop_as_diverged_with_partial_data(paper: Scenario) -> None:
    sc = dataclasses.replace(with_sim(paper, mode="sampled"), follower_control=dataclasses.replace(
        paper.follower_control, K_d=1e7 * np.eye(2)))
    r = armsync.simulate(sc)
    assert r.status == "diverged" and r.failure is not None and r.failure.arm == "follower"
    assert 1 < r.t.size < 30001
    assert all(np.all(np.isfinite(v)) for v in r.signals.values())


@pytest.mark.parametrize(("line", "field"), [
    ("[safety]\nleader_timeout_s = 0.0\n", "safety.leader_timeout_s"),
    ("[safety]\nfault_leader_gap_s = [[2.0, 1.0]]\n", "safety.fault_leader_gap_s"),
    ("[sensors]\nnoise_std = -1.0\n", "sensors.noise_std"),
    ("[actuators]\ntorque_limit = [1.0, 2.0, 3.0]\n", "actuators.torque_limit"),
    ("[plant]\nbackend = \"bullet\"\n", "plant.backend"),
    ("[virtual]\nL1 = [[1.0, 0.0], [0.0, -1.0]]\n", "virtual.L1"),
    ("[simulation]\nt_end = -3.0\n", "simulation.t_end"),
])
def test_malformed_fields_exit_2_naming_the_field(tmp_path: Path, line: str, field: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('base = "paper"\n[simulation]\nmode = "sampled"\n'.replace(
        "[simulation]\nmode = \"sampled\"\n", "") + line)
    proc = subprocess.run([sys.executable, "-m", "armsync.cli", "run", str(path), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, check=False)
    assert proc.returncode == 2, proc.stderr
    assert field in proc.stderr and "Traceback" not in proc.stderr


def test_a_bug_is_reported_as_internal_not_as_bad_input(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
        ) -> None:
    import armsync.engines.simulator
    from armsync.cli import main

    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("an internal bug")

    monkeypatch.setattr(armsync.engines.simulator, "simulate", broken)
    assert main(["run", "paper", "--out", str(tmp_path / "o"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "internal error" in err and "an internal bug" in err


def test_compare_refuses_a_run_shorter_than_its_metric_window(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from armsync.cli import main

    assert main(["compare", "paper", "--t-end", "4", "--out", str(tmp_path / "c")]) == 2
    assert "simulation.t_end" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
