"""Plots of a run with a ``[mapping]`` or with n != m arms: the definitions of metrics.json.

Figure 2, the report's plotly figures and the rerun recording show the sync error
``x - (A x_m + o)`` and the coordination error ``x - (A x_v + o)`` against the mapped
leader (:func:`armsync.analysis.metrics.follower_view`), the estimate error ``x_v - x_m``
in the leader's space; read back from the matplotlib artists, the page's JSON and the
recording, and checked against ``A``, ``o`` applied here and the engine's own ``e``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest

from armsync.analysis.metrics import error_norm, follower_view
from armsync.cli import main
from armsync.config.files import load_scenario
from armsync.engines.simulator import simulate
from armsync.outputs.plots import figure2
from armsync.outputs.view import RECORDING_FILE
from armsync.results.load import load_result
from armsync.results.result import Result
from tests.test_mapping import DOUBLED
from tests.test_report import _array, page_figures
from tests.test_view import CSV_TOL, FLOAT32_TOL, read_rrd

#: The CSV keeps 12 significant digits: differences of values below ~1 m to 1e-9 m.
CSV_DIFF_TOL = 1e-9
#: How far the unmapped |x - x_m| must be from the mapped error for a test to tell them
#: apart [m] (so101-to-ur5: offset |o| = 0.47 m; the doubled paper arm: |x_m| ~ 0.7 m).
APART_M = 0.05
T_END = "1"


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """so101-to-ur5 (5 -> 6 joints, offset map) and ur5-to-panda (6 -> 7, identity), 1 s,
    each run, reported and viewed through the command line."""
    root = tmp_path_factory.mktemp("mapped")
    dirs = {}
    for name in ("so101-to-ur5", "ur5-to-panda"):
        out = root / name
        assert main(["run", name, "--t-end", T_END, "--out", str(out), "--quiet"]) == 0
        assert main(["report", str(out), "--quiet"]) == 0
        assert main(["view", str(out), "--quiet"]) == 0
        dirs[name] = out
    return dirs


def _by_hand(r: Result, name: str) -> np.ndarray:
    """``A x + o`` of the scenario's map, applied here row by row (the oracle)."""
    wm = r.scenario.workspace_map
    return np.asarray(r[name] @ wm.A.T + wm.o)


# -- Figure 2 (matplotlib) -----------------------------------------------------------
def _figure2_rows(r: Result) -> tuple[list[np.ndarray], list[str]]:
    """Each row's position panel: the plotted components as columns, and its y label."""
    fig = figure2(r)
    cols = len(fig.axes) // 3
    panels = [fig.axes[row * cols] for row in range(3)]
    data = [np.column_stack([np.asarray(line.get_ydata(), dtype=float)
                             for line in ax.get_lines()
                             if not str(line.get_label()).startswith("_")])  # not the zero line
            for ax in panels]
    labels = [ax.get_ylabel() for ax in panels]
    plt.close(fig)
    return data, labels


def test_figure2_of_a_doubled_follower_is_x_minus_2_x_m(tmp_path: Path) -> None:
    path = tmp_path / "doubled.toml"
    path.write_text(DOUBLED.replace('mode = "sampled"', 'mode = "sampled"\nt_end = 2.0'))
    r = simulate(load_scenario(path))
    assert r.status == "ok"
    (sync, estimate, coord), labels = _figure2_rows(r)
    assert labels == ["x - (A x_m + o) [m]", "x_v - x_m [m]", "x - (A x_v + o) [m]"]
    np.testing.assert_allclose(sync, r["x"] - 2.0 * r["x_m"], rtol=0, atol=1e-12)  # A = 2 I
    np.testing.assert_allclose(estimate, r["x_v"] - r["x_m"], rtol=0, atol=0)
    np.testing.assert_allclose(coord, r["e"], rtol=0, atol=1e-12)  # the law's own e
    view = follower_view(r)
    np.testing.assert_array_equal(sync, view["x"] - view["x_m"])
    assert np.max(np.abs(sync - (r["x"] - r["x_m"]))) > APART_M  # not the unmapped pair


def test_figure2_of_so101_to_ur5_is_against_the_mapped_leader(runs: dict[str, Path]) -> None:
    r = load_result(runs["so101-to-ur5"])
    assert r.scenario.leader.n == 5 and r.scenario.follower.n == 6
    (sync, estimate, coord), labels = _figure2_rows(r)
    assert labels[0] == "x - (A x_m + o) [m]" and sync.shape == (len(r.t), 3)  # x, y, z
    np.testing.assert_allclose(sync, r["x"] - _by_hand(r, "x_m"), rtol=0, atol=CSV_DIFF_TOL)
    np.testing.assert_allclose(coord, r["e"], rtol=0, atol=CSV_DIFF_TOL)
    np.testing.assert_allclose(estimate, r["x_v"] - r["x_m"], rtol=0, atol=0)
    assert np.min(np.linalg.norm(sync - (r["x"] - r["x_m"]), axis=1)) > APART_M


def test_figure2_of_an_identity_map_with_n_ne_m_is_as_recorded(runs: dict[str, Path]) -> None:
    r = load_result(runs["ur5-to-panda"])
    assert r.scenario.workspace_map.identity and r.scenario.follower.n == 7
    (sync, _, _), labels = _figure2_rows(r)
    assert labels[0] == "x - x_m [m]"
    np.testing.assert_array_equal(sync, (r["x"] - r["x_m"])[:, :3])


# -- the report (plotly JSON in report.html) -----------------------------------------
def _page(directory: Path) -> list[dict[str, Any]]:
    return page_figures((directory / "report.html").read_text())


def test_report_of_so101_to_ur5_plots_the_mapped_errors(runs: dict[str, Path]) -> None:
    d = runs["so101-to-ur5"]
    r = load_result(d)
    figs = _page(d)
    titles = [f["layout"]["title"]["text"] for f in figs]
    # position coordinates (x, y, z): one norm figure, no orientation group
    assert [t.split(" (")[0] for t in titles] == [
        "position error norms", "error components", "tip paths", "joint torques"]
    norms, fig2, tips, torques = (f["data"] for f in figs)
    names = [tr["name"] for tr in norms]
    assert names == ["sync: |x - (A x_m + o)|", "estimate: |x_v - x_m|",
                     "coordination: |x - (A x_v + o)|"]
    sync = _array(norms[0]["y"])
    expected = np.linalg.norm(r["x"] - _by_hand(r, "x_m"), axis=1)
    np.testing.assert_allclose(sync, expected, rtol=0, atol=CSV_DIFF_TOL)  # every sample
    np.testing.assert_allclose(sync, error_norm(follower_view(r), "x", "x_m"), rtol=0, atol=0)
    assert np.min(np.abs(sync - error_norm(r, "x", "x_m"))) > APART_M
    np.testing.assert_allclose(_array(norms[2]["y"]), np.linalg.norm(r["e"], axis=1),
                               rtol=0, atol=CSV_DIFF_TOL)
    # Figure 2: x, y, z components, row titles with the map, the z column is in m
    comps = [tr["name"] for tr in fig2[:3]]
    assert comps == ["x", "y", "z"]
    np.testing.assert_allclose(_array(fig2[2]["y"]), (r["x"] - _by_hand(r, "x_m"))[:, 2],
                               rtol=0, atol=CSV_DIFF_TOL)
    annotations = [a["text"] for a in figs[1]["layout"]["annotations"]]
    assert annotations[:2] == ["x - (A x_m + o) [m]", "d/dt(x - (A x_m + o)) [m/s]"]
    # tip paths: x-y and x-z, the mapped leader beside the follower
    tip_names = {tr["name"] for tr in tips}
    assert {"follower x", "mapped leader A x_m + o", "reference A x_v + o"} <= tip_names
    mapped = next(tr for tr in tips if tr["name"] == "mapped leader A x_m + o")
    np.testing.assert_allclose(_array(mapped["y"]), _by_hand(r, "x_m")[:, 1], atol=1e-12)
    assert len(tips) == 2 * 6
    assert len(torques) == 5 + 6  # n_m leader, n follower joints
    html = (d / "report.html").read_text()
    assert "settling of |x − (A x_m + o)| below" in html
    metrics = json.loads((d / "metrics.json").read_text())  # the plot is metrics.json's
    assert metrics["errors"]["sync"]["position"]["at_end"] == pytest.approx(
        float(sync[-1]), rel=0, abs=CSV_DIFF_TOL)


def test_report_of_ur5_to_panda_has_6_and_7_joints(runs: dict[str, Path]) -> None:
    d = runs["ur5-to-panda"]
    r = load_result(d)
    figs = _page(d)
    assert len(figs) == 5  # position and orientation norms, Figure 2, tips, torques
    pos = figs[0]["data"]
    assert pos[0]["name"] == "sync: |x - x_m|"
    np.testing.assert_allclose(_array(pos[0]["y"]), error_norm(r, "x", "x_m", slice(0, 3)),
                               rtol=0, atol=0)
    torques = [tr["name"] for tr in figs[4]["data"]]
    assert torques == [f"leader joint {j}" for j in range(1, 7)] + [
        f"follower joint {j}" for j in range(1, 8)]
    assert "mapped leader A x_m + o" not in {tr["name"] for tr in figs[3]["data"]}


# -- the rerun recording -------------------------------------------------------------
def test_view_of_so101_to_ur5_plots_and_draws_the_mapped_leader(runs: dict[str, Path]) -> None:
    d = runs["so101-to-ur5"]
    r = load_result(d)
    ent = read_rrd(d / RECORDING_FILE)
    sync = ent["/plots/position_error/sync"]
    assert sync["static"]["SeriesLines:names"] == ["|x - (A x_m + o)|"]
    got = np.array(sync["Scalars:scalars"])[:, 0]
    np.testing.assert_allclose(got, np.linalg.norm(r["x"] - _by_hand(r, "x_m"), axis=1),
                               rtol=0, atol=CSV_TOL)
    assert np.min(np.abs(got - error_norm(r, "x", "x_m"))) > APART_M
    est = np.array(ent["/plots/position_error/estimate"]["Scalars:scalars"])[:, 0]
    np.testing.assert_allclose(est, error_norm(r, "x_v", "x_m"), rtol=0, atol=CSV_TOL)
    assert np.array(ent["/plots/torque/leader"]["Scalars:scalars"]).shape == (len(r.t), 5)
    assert np.array(ent["/plots/torque/follower"]["Scalars:scalars"]).shape == (len(r.t), 6)
    # the follower's target and reference, drawn in its space at the pose times
    for entity, name in (("mapped_leader", "x_m"), ("reference", "x_v")):
        pts = ent[f"/world/follower/{entity}"]
        t_f = pts["t_ns"] * 1e-9
        assert len(t_f) == 51 and math.isclose(t_f[-1], 1.0)
        want = np.column_stack([np.interp(t_f, r.t, c) for c in _by_hand(r, name).T])
        np.testing.assert_allclose(np.array([p[0] for p in pts["Points3D:positions"]]), want,
                                   rtol=0, atol=2 * FLOAT32_TOL)
    # the follower's tool point at the last pose: nearer its mapped leader than x_m
    tip = np.array(ent["/world/follower/skeleton"]["LineStrips3D:strips"][-1][0])[-1]
    target = np.array(ent["/world/follower/mapped_leader"]["Points3D:positions"][-1][0])
    assert np.linalg.norm(tip - target) < np.linalg.norm(tip - r["x_m"][-1])


def test_view_of_ur5_to_panda_is_as_recorded(runs: dict[str, Path]) -> None:
    d = runs["ur5-to-panda"]
    r = load_result(d)
    ent = read_rrd(d / RECORDING_FILE)
    sync = ent["/plots/position_error/sync"]
    assert sync["static"]["SeriesLines:names"] == ["|x - x_m|"]
    np.testing.assert_allclose(np.array(sync["Scalars:scalars"])[:, 0],
                               error_norm(r, "x", "x_m", slice(0, 3)), rtol=0, atol=CSV_TOL)
    assert "/plots/orientation_error/sync" in ent
    assert "/world/follower/mapped_leader" not in ent  # the identity map: nothing mapped
    assert np.array(ent["/plots/torque/leader"]["Scalars:scalars"]).shape == (len(r.t), 6)
    assert np.array(ent["/plots/torque/follower"]["Scalars:scalars"]).shape == (len(r.t), 7)
