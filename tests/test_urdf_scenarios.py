"""Closed loops on URDF arms: ur5-to-ur10 and z1-to-ur5."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.analysis.bounds import predict_virtual_error
from armsync.analysis.metrics import compute_metrics
from armsync.cli import main
from armsync.results.result import Result
from tests.conftest import with_sim

#: LSODA at rtol 1e-10: the virtual error follows its linear prediction (the leader's
#: inverse dynamics is exact) to this, in m and rad.
PREDICTION_TOL = 1e-6


@pytest.fixture(scope="module")
def ur5_to_ur10() -> Result:
    return armsync.simulate(armsync.load_scenario("ur5-to-ur10"))


def test_ur5_to_ur10_converges(ur5_to_ur10: Result) -> None:
    r = ur5_to_ur10
    assert r.status == "ok" and r.t[-1] == 15.0 and r["x"].shape[1] == 6
    m = compute_metrics(r)
    # stated bound: 5 s after the path ends, the follower is within 5 mm and 5 mrad of the
    # leader (measured 3.0 mm, 2.5 mrad), and within 0.1 mm / 0.1 mrad of the virtual one
    assert m["errors"]["sync"]["position"]["at_end"] < 5e-3
    assert m["errors"]["sync"]["orientation"]["at_end"] < 5e-3
    assert m["errors"]["coordination"]["position"]["at_end"] < 1e-4
    assert m["errors"]["coordination"]["orientation"]["at_end"] < 1e-4
    # and the remaining error is the virtual manipulator's, which (12) predicts exactly
    pred = predict_virtual_error(r.scenario, r.t)
    assert np.max(np.abs(r["e_v"] - pred)) < PREDICTION_TOL


def test_z1_to_ur5_short_run_follows_the_prediction() -> None:
    sc = with_sim(armsync.load_scenario("z1-to-ur5"), t_end=3.0)
    r = armsync.simulate(sc)
    assert r.status == "ok"
    assert np.max(np.abs(r["e_v"] - predict_virtual_error(sc, r.t))) < PREDICTION_TOL
    assert compute_metrics(r)["errors"]["coordination"]["position"]["at_end"] < 0.02


def test_urdf_run_writes_readable_outputs(tmp_path: Path) -> None:
    scen = tmp_path / "s.toml"
    scen.write_text('base = "ur5-to-ur10"\nname = "short"\n[simulation]\nt_end = 0.5\n'
                    'mode = "sampled"\n')
    assert main(["run", str(scen), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    import json

    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert set(m["errors"]["sync"]) == {"position", "velocity", "orientation",
                                        "orientation_rate"}
    header = (tmp_path / "o" / "timeseries.csv").read_text().split("\n", 1)[0].split(",")
    assert {"x_m_3 [m]", "x_m_6 [rad]", "dx_4 [rad/s]", "tau_6 [N m]"} <= set(header)
    again = armsync.load_scenario(tmp_path / "o" / "scenario.toml")
    assert again.follower.urdf == "ur10" and again.leader.n == 6


def test_urdf_scenario_errors_name_the_field(tmp_path: Path) -> None:
    cases = {
        'base = "ur5-to-ur10"\n[leader]\nframe = "nope"\n': "leader.frame",
        'base = "ur5-to-ur10"\n[follower]\nurdf = "nope"\n': "follower.urdf",
        'base = "ur5-to-ur10"\n[leader]\nmodel = "sdf"\n': "leader.model",
        'base = "ur5-to-ur10"\n[leader]\nurdf = "so101"\nframe = "gripper_frame_link"\n'
        'lock_joints = {gripper = 0.0}\n': "leader.coordinates: so101 has 5 joints",
        'base = "ur5-to-ur10"\n[initial]\nx = [3.0, 0, 0, 0, 0, 0]\n': "initial.x",
        'base = "ur5-to-ur10"\n[initial]\nx = [0.3, 0.2]\n': "initial.x",
    }
    for text, field in cases.items():
        path = tmp_path / "bad.toml"
        path.write_text(text)
        with pytest.raises(ValueError) as info:
            armsync.load_scenario(path)
        assert str(info.value).startswith(field), (field, str(info.value))
