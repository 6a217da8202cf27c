"""The follower's blind spot: the paper's law against the two named feed-forward options."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.analysis.metrics import compute_metrics
from armsync.cli import main
from armsync.config import FOLLOWER_LAWS
from armsync.models.opspace import opspace_terms
from armsync.results.result import Result


@pytest.fixture(scope="module")
def torque_drive_runs() -> dict[str, Result]:
    sc = armsync.load_scenario("paper-torque-drive")
    return {law: armsync.simulate(dataclasses.replace(sc, follower_control=dataclasses.replace(
        sc.follower_control, law=law))) for law in FOLLOWER_LAWS
        if law != "adaptive"}  # (sampled only: tests/test_model_error.py)


def test_feed_forward_shrinks_the_torque_drive_lag(torque_drive_runs: dict[str, Result]
                                                   ) -> None:
    rms = {law: compute_metrics(r)["errors"]["sync"]["position"]["rms"]
           for law, r in torque_drive_runs.items()}
    # measured: paper 0.156 m, virtual-ff 0.047 m, oracle-ff 0.012 m
    assert rms["oracle-ff"] < rms["virtual-ff"] < 0.5 * rms["paper"]
    for r in torque_drive_runs.values():
        assert r.status == "ok"


def test_estimate_is_unchanged_by_the_follower_law(torque_drive_runs: dict[str, Result]
                                                   ) -> None:
    """The virtual manipulator does not see the follower: e_v is identical for every law."""
    ref = torque_drive_runs["paper"]["e_v"]
    for r in torque_drive_runs.values():
        assert np.max(np.abs(r["e_v"] - ref)) < 1e-9


def test_oracle_feed_forward_removes_the_disturbance(torque_drive_runs: dict[str, Result]
                                                     ) -> None:
    """With v = dx_m the follower loop is M ds + (C + F + K_d) s + K_p e = 0 (no forcing)."""
    r = torque_drive_runs["oracle-ff"]
    sc = r.scenario
    ds = np.gradient(r["s"], r.t, axis=0)
    g = sc.follower_control
    worst = 0.0
    for k in range(2000, r.t.size - 1, 1499):
        op = opspace_terms(sc.follower, r["q"][k], r["dq"][k])
        lhs = op.M_x @ ds[k] + (op.C_x + op.F_x + g.K_d) @ r["s"][k] + g.K_p @ r["e"][k]
        scale = np.max(np.abs(op.M_x @ ds[k])) + np.max(np.abs(g.K_p @ r["e"][k])) + 1e-9
        worst = max(worst, float(np.max(np.abs(lhs)) / scale))
    assert worst < 1e-3


def test_run_follower_option_on_the_command_line(tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text('base = "paper"\nname = "short"\n[simulation]\nt_end = 1.0\n')
    assert main(["run", str(scen), "--follower", "virtual-ff", "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    assert 'law = "virtual-ff"' in (tmp_path / "o" / "scenario.toml").read_text()


def test_theory_and_sweep_gains_commands(tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text('base = "paper"\nname = "short"\n[simulation]\nt_end = 12.0\n')
    out = tmp_path / "theory"
    assert main(["theory", str(scen), "--out", str(out), "--delta-v", "0.05", "--quiet"]) == 0
    rep = json.loads((out / "stability.json").read_text())
    assert rep["leader_jacobian_bound_J_M"] == pytest.approx(5 ** 0.5)
    assert set(rep["designed_gains"]) == {"paper", "corrected"}
    assert rep["scenario_gains_balls"]["paper"]["delta_v"] is None  # L = I is below (16)
    assert rep["lyapunov"]["dVv_eq14_vs_numeric_max_rel"] < 1e-4
    assert (out / "lyapunov.png").exists() and (out / "figure2.png").exists()
    sw = tmp_path / "sweep"
    assert main(["sweep-gains", str(scen), "--out", str(sw), "--k", "2", "4", "--rules",
                 "fixed", "--workers", "1", "--quiet"]) == 0
    lines = (sw / "gain_sweep.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:6] == ["k", "kp_kd_rule", "bound_estimate_m", "bound_sync_m",
                          "bound_estimate_velocity_mps", "status"]
    rows = [dict(zip(header, ln.split(","), strict=True)) for ln in lines[1:]]
    assert [r["k"] for r in rows] == ["2.0", "4.0"] and all(r["status"] == "ok" for r in rows)
    assert float(rows[1]["bound_estimate_m"]) < float(rows[0]["bound_estimate_m"])
    assert (sw / "gain_sweep.png").exists()


def test_theory_on_a_run_shorter_than_the_window(tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text('base = "paper"\nname = "short"\n[simulation]\nt_end = 0.5\n')
    assert main(["theory", str(scen), "--out", str(tmp_path / "o")]) == 0
    rep = json.loads((tmp_path / "o" / "stability.json").read_text())
    assert rep["empirical_bounds"]["sup_norm_ev_z"] is None
    assert rep["lyapunov"]["dVv_eq14_vs_numeric_max_rel"] is None
