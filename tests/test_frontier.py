"""Bandwidth frontiers (issue 18): the rule, the front, equality with the comparison at
1 rad/s, and two sources' estimates reproduced with plain numpy outside the package."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from armsync.analysis.frontier import (
    best_bandwidths,
    groups,
    mark_fronts,
    markdown,
    pareto,
    tv_limits,
)
from armsync.cli import main
from armsync.config import SOURCES, Scenario
from armsync.config.hardware import SensorSettings
from armsync.control.estimators import bandwidth_of
from armsync.engines.simulator import simulate
from armsync.errors import InputError
from armsync.studies.comparison import (
    CONDITIONS,
    at_bandwidth,
    compare,
    frontier_jobs,
    run_frontier,
    variant,
)

#: Today's comparison table (docs/comparison.md, "equal bandwidth", ideal sensing, paper
#: scenario, 1 kHz sampled, window [5, 25] s), as printed there: 4 significant digits.
TODAY_SYNC_RMS_M = {"virtual-manipulator": 0.08311, "oracle": 0.06682,
                    "finite-difference": 0.06741, "dirty-derivative": 0.08685,
                    "high-gain-observer": 0.0699}
TODAY_TV_NM_PER_S = {"virtual-manipulator": 400, "oracle": 643, "finite-difference": 375,
                     "dirty-derivative": 354, "high-gain-observer": 376}
#: Half a unit in the 4th significant digit, relative (the table's rounding).
PRINTED_REL = 5e-4
#: The torque variations are printed to 3 digits, and finite difference's 375 was measured
#: before issue 17 (374.46 since): 0.5 %.
PRINTED_TV_REL = 5e-3
#: Plain numpy against the compiled loop: the same float operations, in another order.
REPRODUCED_ABS_MPS = 1e-9


def _row(source: str, b: float | None, cond: str, rms: float, tv: float, seed: int = 0,
         status: str = "ok") -> dict[str, object]:
    return {"source": source, "bandwidth_rad_s": b, "condition": cond, "seed": seed,
            "sync_rms_m": rms, "sync_peak_m": rms, "velocity_rms_mps": 0.0,
            "torque_peak_Nm": 1.0, "torque_tv_Nm_per_s": tv, "status": status}


def test_pareto_front_of_hand_made_points() -> None:
    pts = [(1.0, 5.0), (2.0, 3.0), (3.0, 3.0), (4.0, 1.0), (0.5, 9.0), (5.0, 5.0),
           (math.nan, 0.1), (2.0, 3.0)]
    assert pareto(pts) == [True, True, False, True, True, False, False, True]


def test_best_bandwidth_rule_and_medians_over_seeds() -> None:
    rows = [_row("oracle", None, "c", 0.10, 100.0),
            # medians over seeds: B = 1 -> (0.3, 100), B = 10 -> (0.2, 250), B = 100 too rough
            _row("virtual-manipulator", 1.0, "c", 0.3, 90.0, 0),
            _row("virtual-manipulator", 1.0, "c", 0.3, 110.0, 1),
            _row("virtual-manipulator", 10.0, "c", 0.2, 250.0),
            _row("virtual-manipulator", 100.0, "c", 0.05, 400.0),
            _row("dirty-derivative", 1.0, "c", 0.01, 10.0, 0),
            _row("dirty-derivative", 1.0, "c", 0.01, 10.0, 1, status="diverged"),
            _row("finite-difference", None, "c", 0.09, 1e6)]
    gs = groups(rows)
    vm1 = next(g for g in gs if g["source"] == "virtual-manipulator" and g["bandwidth_rad_s"]
               == 1.0)
    assert (vm1["n"], vm1["failed"], vm1["torque_tv_Nm_per_s"]) == (2, 0, 100.0)
    assert tv_limits(gs, 3.0) == {"c": 300.0}
    best = best_bandwidths(gs, 3.0)
    assert best[("c", "virtual-manipulator")]["bandwidth_rad_s"] == 10.0  # type: ignore[index]
    assert best[("c", "dirty-derivative")] is None  # its only point has a failed run
    assert best[("c", "finite-difference")] is None  # 1e6 > 300
    assert best_bandwidths(gs, 5.0)[("c", "virtual-manipulator")][  # type: ignore[index]
        "bandwidth_rad_s"] == 100.0
    front = {(g["source"], g["bandwidth_rad_s"]) for g in mark_fronts(gs) if g["on_front"]}
    # B = 1 and B = 10 are dominated by the oracle, the difference by B = 100; the dirty
    # derivative's point has a failed run and takes no part
    assert front == {("oracle", None), ("virtual-manipulator", 100.0)}
    md = markdown(rows, 3.0)
    assert "| virtual-manipulator | 0.2 @ 10 |" in md and "none within limit" in md


def test_at_bandwidth_keeps_the_damping_ratio(paper: Scenario) -> None:
    zeta0 = paper.virtual.L1[0, 0] / (2 * math.sqrt(paper.virtual.L2[0, 0]))
    for b in (0.3, 7.0, 100.0):
        v = at_bandwidth(paper, b).virtual
        assert bandwidth_of(v.L2) == pytest.approx(b, rel=1e-12)
        assert v.L1[0, 0] / (2 * math.sqrt(v.L2[0, 0])) == pytest.approx(zeta0, rel=1e-12)
    with pytest.raises(InputError, match="--bandwidths"):
        frontier_jobs(["oracle"], [0.0], ["ideal"], 1)


def test_jobs_run_each_source_at_each_bandwidth_seeds_only_where_random() -> None:
    jobs = frontier_jobs(["virtual-manipulator", "finite-difference"], [1.0, 10.0],
                         ["ideal", "noise-1e-4"], 3)
    vm = [j for j in jobs if j[0] == "virtual-manipulator"]
    assert len(vm) == 2 * (1 + 3)
    assert [j for j in jobs if j[0] == "finite-difference"] == [
        ("finite-difference", None, "ideal", 0)] + [
        ("finite-difference", None, "noise-1e-4", s) for s in range(3)]
    assert sum(j[0] == "oracle" for j in jobs) == 4  # added: the reference of the rule
    assert len(jobs) == 8 + 4 + 4
    with pytest.raises(InputError, match="--sources: unknown 'magic'"):
        frontier_jobs(["magic"], [1.0], ["ideal"], 1)
    with pytest.raises(InputError, match="condition: unknown 'fog'"):
        frontier_jobs(["oracle"], [1.0], ["fog"], 1)


def test_new_conditions_are_in_the_table_and_draw_at_random_only_where_they_should() -> None:
    for name in ("quantized-2^12", "noise-1e-3", "delay-10ms", "delay-50ms", "delay-100ms",
                 "jitter-0.5ms", "drops-50%", "ideal", "delay-5ms"):
        assert name in CONDITIONS
    assert CONDITIONS["delay-100ms"] == {"delay_s": 0.1}
    assert SensorSettings(**CONDITIONS["jitter-0.5ms"]).random
    assert not SensorSettings(**CONDITIONS["delay-50ms"]).random
    assert CONDITIONS["link-delay-50ms"] == {"link": {"delay_s": 0.05}}  # [link], not sensors
    assert list(frontier_jobs(["oracle"], [1.0], ["link-delay-50ms", "link-loss-10%"], 2)) == [
        ("oracle", None, "link-delay-50ms", 0), ("oracle", None, "link-loss-10%", 0),
        ("oracle", None, "link-loss-10%", 1)]


def test_at_one_rad_per_s_and_ideal_the_frontier_is_todays_table(paper: Scenario) -> None:
    """Same runs, same numbers: bit for bit against compare(), and the printed table."""
    old = compare(paper, sources=SOURCES, conditions=["ideal"], seeds=1, workers=2)
    new = run_frontier(paper, [(s, 1.0, "ideal", 0) for s in SOURCES], workers=2)
    for a, b in zip(old, new, strict=True):
        assert b["bandwidth_rad_s"] == 1.0
        assert {k: b[k] for k in a} == a
    for r in new:
        if r["source"] in TODAY_SYNC_RMS_M:
            assert r["sync_rms_m"] == pytest.approx(TODAY_SYNC_RMS_M[r["source"]],
                                                    rel=PRINTED_REL)
            assert r["torque_tv_Nm_per_s"] == pytest.approx(TODAY_TV_NM_PER_S[r["source"]],
                                                            rel=PRINTED_TV_REL)


def _short(sc: Scenario, t_end: float = 6.0) -> Scenario:
    import dataclasses

    return dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, t_end=t_end))


def test_finite_difference_estimate_reproduced_with_numpy(paper: Scenario) -> None:
    """v_k = (x_m[k] - x_m[k-1]) / h on the recorded leader position is the v_ref used.

    For a source other than the virtual manipulator the run records its reference in
    ``x_v`` (x_ref) and ``dx_v`` (v_ref), which the metrics' estimate error reads.
    """
    r = simulate(variant(_short(paper), "finite-difference", "ideal", 0, 10.0))
    x_m, t = r["x_m"], r.t
    v = (x_m[1:] - x_m[:-1]) / np.diff(t)[:, None]
    assert np.max(np.abs(v - r["dx_v"][1:])) <= REPRODUCED_ABS_MPS
    assert np.max(np.abs(r["dx_v"][1:])) > 0.1  # a real signal, not zeros
    assert np.array_equal(r["x_v"], x_m)  # ideal sensing: x_ref is the leader's x_m


@pytest.mark.parametrize("bandwidth", [3.0, 30.0])
def test_dirty_derivative_is_a_prefiltered_difference_reproduced_with_numpy(
        paper: Scenario, bandwidth: float) -> None:
    """A first-order low-pass at B on x_m (exact discretization, a = 1 - exp(-B h)), then
    the backward difference: the dirty derivative's v_ref at B, as estimators.py says.

    So "finite difference with a first-order pre-filter at B" is the dirty derivative at B
    (at a fixed sample period), and the frontier runs it once, under that name.
    """
    r = simulate(variant(_short(paper), "dirty-derivative", "ideal", 0, bandwidth))
    x_m, h = r["x_m"], paper.simulation.dt

    def prefiltered(b: float) -> np.ndarray:
        a = 1.0 - math.exp(-b * h)
        y = np.empty_like(x_m)
        y[0] = x_m[0]
        for k in range(1, len(x_m)):
            y[k] = y[k - 1] + a * (x_m[k] - y[k - 1])
        return np.vstack([np.zeros((1, x_m.shape[1])), np.diff(y, axis=0) / h])

    assert np.max(np.abs(prefiltered(bandwidth) - r["dx_v"])) <= REPRODUCED_ABS_MPS
    # and the bandwidth reached the estimator: the filter at another B does not match
    assert np.max(np.abs(prefiltered(2 * bandwidth) - r["dx_v"])) > 1e3 * REPRODUCED_ABS_MPS


def test_compare_bandwidths_end_to_end_and_its_report(tmp_path: Path) -> None:
    out = tmp_path / "fr"
    assert main(["compare", "paper", "--bandwidths", "1", "10", "--t-end", "6", "--sources",
                 "virtual-manipulator", "dirty-derivative", "--conditions", "ideal",
                 "--workers", "2", "--quiet", "--out", str(out)]) == 0
    with (out / "frontier.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["source"], r["bandwidth_rad_s"]) for r in rows] == [
        ("virtual-manipulator", "1.0"), ("virtual-manipulator", "10.0"),
        ("dirty-derivative", "1.0"), ("dirty-derivative", "10.0"), ("oracle", "")]
    assert all(r["status"] == "ok" for r in rows)
    # a faster dirty derivative lags less: smaller sync error, rougher torque
    dd = {r["bandwidth_rad_s"]: r for r in rows if r["source"] == "dirty-derivative"}
    assert float(dd["10.0"]["sync_rms_m"]) < float(dd["1.0"]["sync_rms_m"])
    assert float(dd["10.0"]["torque_tv_Nm_per_s"]) > float(dd["1.0"]["torque_tv_Nm_per_s"])
    md = (out / "frontier.md").read_text()
    assert "## Each source at its best" in md and "## ideal (torque limit" in md
    assert (out / "frontier.png").stat().st_size > 10_000
    assert main(["report", str(out), "--quiet"]) == 0
    html = (out / "report.html").read_text()
    assert "Each source at its best (bandwidth frontiers)" in html
    assert "frontier.png" in html and "data:image/png;base64" in html


def test_dask_local_cluster_gives_the_same_rows(paper: Scenario) -> None:
    from distributed import LocalCluster

    sc = _short(paper)
    jobs = frontier_jobs(["finite-difference", "dirty-derivative"], [2.0, 20.0],
                         ["ideal", "noise-1e-4"], 2)
    local = run_frontier(sc, jobs, workers=1)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        dask = run_frontier(sc, jobs, scheduler=cluster.scheduler_address)
    assert dask == local


def test_a_wrong_scheduler_or_no_bandwidths_is_exit_2(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "paper", "--scheduler", "tcp://127.0.0.1:9", "--out",
                 str(tmp_path / "a"), "--quiet"]) == 2
    assert "give the bandwidths too" in capsys.readouterr().err
    assert main(["compare", "paper", "--bandwidths", "1", "--scheduler", "nowhere", "--out",
                 str(tmp_path / "b"), "--quiet", "--t-end", "6"]) == 2
    err = capsys.readouterr().err
    assert "--scheduler: expected an address like tcp://host:8786" in err
    assert "Traceback" not in err
