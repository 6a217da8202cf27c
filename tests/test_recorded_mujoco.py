"""A recorded leader with the MuJoCo follower plant: only the follower is simulated.

The oracle is the ODE plant on the same recording. For the two-link arm the MuJoCo model
lacks only the rotor coupling ``k_r2 I_m2`` of ``M12`` (:mod:`armsync.engines.plants`); with
``I_m2 = 0`` there is nothing to lose and both plants take the same RK4 steps, so they
must agree to round-off. A URDF follower is MuJoCo's import of the URDF Pinocchio loads:
the same rigid bodies, round-off again. The ``[link]`` runs check that the link acts the
same on either plant.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.analysis.metrics import compute_metrics
from armsync.config import Scenario
from armsync.config.files import load_scenario
from armsync.config.hardware import PlantBackend, PlantSettings
from armsync.config.link import LinkSettings
from armsync.engines import engine_name
from armsync.fast.backend import Backend

#: paper-recorded over [5, 25] s: sync rms 0.0831167 m on MuJoCo against 0.0831117 m on
#: the ODE plant, a difference of 5.0e-6 m (the lost coupling k_r2 I_m2); 4x margin.
PAPER_RMS_GAP = 2e-5
#: paper-recorded, max |x_mujoco - x_ode| over the 30 s: measured 1.2e-5 m; 4x margin
#: (docs/realistic.md derives 2.4e-3 m for the mismatch from the model error).
PAPER_X_GAP = 5e-5
#: Plants with the same rigid bodies and the same RK4 steps, largest difference over the
#: signals of :func:`_gap`: measured 3.8e-15 (two-link, I_m2 = 0, 3 s), 2.0e-15 (UR10 after
#: a recorded UR5, 2 s), 3.9e-15 (with the link, 3 s).
ROUNDOFF = 1e-11
#: The [link] of docs/teleoperation.md: 50 ms, 5 ms jitter, 10 % loss, seeded.
LINK = LinkSettings(delay_s=0.05, jitter_s=0.005, loss_probability=0.1, seed=1)


def _on(sc: Scenario, backend: PlantBackend = "mujoco") -> Scenario:
    """``sc`` on the ``backend`` plant (for MuJoCo: RK4, 0.5 ms steps, the defaults)."""
    return dataclasses.replace(sc, plant=PlantSettings(backend=backend))


def _short(sc: Scenario, t_end: float, backend: Backend = "auto") -> Scenario:
    """``sc`` sampled at 1 kHz up to ``t_end`` on the simulation ``backend``."""
    return dataclasses.replace(sc, simulation=dataclasses.replace(
        sc.simulation, mode="sampled", t_end=t_end, backend=backend))


def _no_coupling(sc: Scenario, *arms: str) -> Scenario:
    """``sc`` with ``I_m2 = 0`` on ``arms``: nothing the MuJoCo two-link arm lacks."""
    return dataclasses.replace(sc, **{a: dataclasses.replace(getattr(sc, a), I_m2=0.0)
                                      for a in arms})


def _gap(a: armsync.Result, b: armsync.Result, names: tuple[str, ...] = (
        "x", "x_m", "x_v", "q_m", "q", "dq")) -> float:
    """The largest difference between two runs over the signals ``names``."""
    return max(float(np.abs(b[k] - a[k]).max()) for k in names)


def test_paper_recorded_runs_on_mujoco_close_to_the_ode_plant() -> None:
    rec = load_scenario("paper-recorded")
    mj = _on(rec)
    assert engine_name(mj) == "realistic"
    a, b = armsync.simulate(rec), armsync.simulate(mj)
    ma, mb = compute_metrics(a), compute_metrics(b)
    assert mb["status"] == "ok" and mb["t_end_s"] == 30.0
    rms_ode, rms_mj = (m["errors"]["sync"]["position"]["rms"] for m in (ma, mb))
    assert abs(rms_mj - rms_ode) <= PAPER_RMS_GAP, (rms_ode, rms_mj)
    assert 0 < np.abs(b["x"] - a["x"]).max() <= PAPER_X_GAP  # 0: MuJoCo was not used
    assert np.array_equal(b["q_m"], a["q_m"])  # the leader is the recording, not a plant
    assert mb["max_abs_joint_torque_Nm"]["leader"] == [None, None]


@pytest.mark.parametrize("backend", ["auto", "numpy"])  # engine-driven, Python-driven
def test_without_the_lost_coupling_mujoco_is_the_ode_plant(backend: Backend) -> None:
    rec = _short(_no_coupling(load_scenario("paper-recorded"), "follower"), 3.0, backend)
    a, b = armsync.simulate(rec), armsync.simulate(_on(rec))
    assert b.status == "ok" and b.t[-1] == 3.0
    assert np.array_equal(b["q_m"], a["q_m"]) and _gap(a, b) <= ROUNDOFF


def _ur5_recording(tmp: Path, t_end: float) -> tuple[Path, armsync.Result]:
    """A scenario file replaying the UR5 leader of a sampled ur5-to-ur10 run, and that run."""
    sim = armsync.simulate(_short(load_scenario("ur5-to-ur10"), t_end))
    cols = [f"q{i + 1}" for i in range(sim["q_m"].shape[1])]
    np.savetxt(tmp / "ur5.csv", np.column_stack([sim.t, sim["q_m"]]), fmt="%.17g",
               delimiter=",", header="t," + ",".join(cols), comments="")
    path = tmp / "ur5-recorded.toml"
    path.write_text(f'base = "ur5-to-ur10"\nname = "ur5-recorded"\n[leader]\n'
                    f'source = "recorded"\n[leader.recording]\npath = "ur5.csv"\n'
                    f'joint_columns = {json.dumps(cols)}\n[simulation]\nmode = "sampled"\n'
                    f't_end = {t_end!r}\n[plant]\nbackend = "mujoco"\n')
    return path, sim


def test_a_urdf_follower_in_mujoco_follows_a_recorded_urdf_leader(tmp_path: Path) -> None:
    """UR10 in MuJoCo after a recorded UR5: the simulated leader's run, to round-off."""
    path, sim = _ur5_recording(tmp_path, 2.0)
    mj = load_scenario(path)
    assert mj.plant.backend == "mujoco" and engine_name(mj) == "realistic"
    b = armsync.simulate(mj)  # the ODE plant on this recording is ``sim`` (measured: 0.0)
    assert b.status == "ok" and b.t[-1] == 2.0
    assert np.array_equal(b["q_m"], sim["q_m"]) and _gap(sim, b) <= ROUNDOFF
    end = compute_metrics(b)["errors"]["sync"]["position"]["at_end"]
    assert abs(end - 0.025922) < 1e-5  # 2.5922e-2 m, docs/realistic.md's simulated leader
    assert np.all(np.isnan(b["tau_m"]))


@pytest.mark.parametrize("name", ["paper", "paper-recorded"])
def test_the_link_acts_the_same_on_the_mujoco_plant(name: str) -> None:
    """[link] with MuJoCo: the same packets, ages and, without the coupling, the same run."""
    sc = _short(_no_coupling(load_scenario(name), "leader", "follower"), 3.0)
    linked = dataclasses.replace(sc, link=LINK)
    a, b = armsync.simulate(linked), armsync.simulate(_on(linked))
    plain = armsync.simulate(_on(sc))
    assert b.status == "ok" and b.t[-1] == 3.0
    assert b.hardware["link"] == a.hardware["link"]
    rep = b.hardware["link"]
    assert rep["packets_sent"] == 3001 and 0.07 < rep["loss_fraction"] < 0.13
    assert 0.05 <= rep["latency_mean_s"] <= 0.056 and "link" not in plain.hardware
    assert np.array_equal(b["link_age_s"], a["link_age_s"], equal_nan=True)
    assert _gap(a, b) <= ROUNDOFF
    assert np.abs(b["x"] - plain["x"]).max() > 1e-3  # the link changed the run
