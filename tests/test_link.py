"""The leader -> follower link ([link]): ideal = no link, pure delay, loss, jitter, backends."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import armsync
from armsync.analysis.metrics import compute_metrics
from armsync.config import Scenario
from armsync.config.files import ScenarioError, from_dict, load_scenario, resolve
from armsync.config.hardware import SensorSettings
from armsync.config.link import LinkSettings
from armsync.engines import engine_name
from armsync.errors import InputError
from armsync.hardware.link import SAMPLE, link_dtype, link_step
from armsync.results.result import SIGNALS

DT = 1e-3  # the paper's controller period


def _short(name: str, t_end: float, **changes: object) -> Scenario:
    sc = load_scenario(name)
    sim = dataclasses.replace(sc.simulation, mode="sampled", t_end=t_end)
    return dataclasses.replace(sc, simulation=sim, **changes)  # type: ignore[arg-type]


def _fd(sc: Scenario) -> Scenario:
    """``sc`` with the finite-difference source, whose x_v is x_m of the sample received."""
    fc = dataclasses.replace(sc.follower_control, velocity_source="finite-difference")
    return dataclasses.replace(sc, follower_control=fc)


def test_the_default_link_is_ideal_and_changes_no_engine() -> None:
    paper = load_scenario("paper")
    assert paper.link == LinkSettings() and paper.link.ideal and not paper.link.random
    assert engine_name(dataclasses.replace(paper, simulation=dataclasses.replace(
        paper.simulation, mode="sampled"))) == "sampled"
    linked = dataclasses.replace(paper, simulation=dataclasses.replace(
        paper.simulation, mode="sampled"), link=LinkSettings(delay_s=0.01))
    assert engine_name(linked) == "realistic"


def test_a_zero_latency_link_at_the_controller_rate_is_the_ideal_sampled_loop_bitwise() -> None:
    """The link's path on: every packet arrives at its tick; the paper's run, bit for bit."""
    plain = armsync.simulate(_short("paper", 3.0))
    linked = armsync.simulate(_short("paper", 3.0, link=LinkSettings(rate_hz=1000.0)))
    assert engine_name(linked.scenario) == "realistic" and linked.status == "ok"
    for name in SIGNALS:
        assert np.array_equal(plain[name], linked[name], equal_nan=True), name
    assert compute_metrics(plain)["errors"] == compute_metrics(linked)["errors"]
    rep = linked.hardware["link"]
    assert rep["packets_sent"] == 3001 and rep["loss_fraction"] == 0.0
    assert rep["latency_max_s"] == 0.0 and rep["age_max_s"] == 0.0
    assert "link" not in plain.hardware


@pytest.mark.parametrize("name", ["paper", "paper-recorded"])
def test_a_pure_delay_gives_the_follower_side_the_leader_sample_from_d_earlier(name: str) -> None:
    """x_v of the finite-difference source is x_m of the sample received: exactly shifted."""
    D, lag = 0.05, 50
    base = armsync.simulate(_fd(_short(name, 2.0)))
    late = armsync.simulate(_fd(_short(name, 2.0, link=LinkSettings(delay_s=D))))
    assert base.status == late.status == "ok"
    assert np.array_equal(late["x_v"][lag:], base["x_v"][:-lag])  # bit for bit, D later
    assert np.array_equal(late["x_m"], base["x_m"])  # the leader itself is not delayed
    assert not np.array_equal(late["x_v"][lag:], base["x_v"][lag:])
    age = late["link_age_s"][:, 0]
    np.testing.assert_allclose(age[lag:], D, rtol=0, atol=1e-12)
    rep = late.hardware["link"]
    assert rep["latency_mean_s"] == pytest.approx(D, abs=1e-12)
    assert rep["packets_lost"] == 0 and late.hardware["leader_samples_missed"] == 0


def test_loss_gives_a_measured_loss_fraction_near_p_and_the_watchdog_sees_each_gap() -> None:
    p = 0.2
    r = armsync.simulate(_short("paper", 5.0, link=LinkSettings(loss_probability=p, seed=7)))
    rep = r.hardware["link"]
    N = rep["packets_sent"]
    assert N == 5001 and r.status == "ok"
    sigma = math.sqrt(p * (1 - p) / N)
    assert abs(rep["loss_fraction"] - p) < 4.5 * sigma  # fails about once in 1e5 seeds
    # one packet per tick, no latency: a tick without a packet is a tick the watchdog missed
    assert r.hardware["leader_samples_missed"] == rep["packets_lost"] > 0


def test_jitter_reorders_packets_but_the_received_sample_never_goes_back_in_time() -> None:
    D, J = 0.005, 0.02
    r = armsync.simulate(_short("paper", 3.0, link=LinkSettings(delay_s=D, jitter_s=J)))
    rep = r.hardware["link"]
    assert rep["packets_stale"] > 100  # many arrived after a newer one: reordering happened
    age = r["link_age_s"][:, 0]
    stamp = r.t - age
    assert np.all(np.diff(stamp) >= -1e-12)
    assert age.max() <= D + J + DT + 1e-9
    assert D <= rep["latency_mean_s"] <= D + J and rep["latency_max_s"] <= D + J + DT


def test_the_link_law_keeps_the_newest_stamp_of_out_of_order_packets() -> None:
    """link_step alone: a packet overtaken by a newer one is not used when it arrives."""
    L = np.zeros(1, link_dtype(1))[0]
    L["on"], L["every"], L["delay"], L["jitter"] = True, 1, 0.0, 1.0
    L["held_t"], L["held_q"] = 0.0, [0.0]
    B = np.zeros((8, SAMPLE + 1))
    # packet 1 (stamp 0.1) takes 0.5 s, packet 2 (stamp 0.2) takes 0.1 s
    q, fresh, _ = link_step(L, B, 0.1, 0.1, np.array([1.0]), True, 0.9, 0.5)
    assert (q[0], fresh) == (0.0, True) and not L["got"]  # the initial reading, as fresh
    q, fresh, age = link_step(L, B, 0.2, 0.2, np.array([2.0]), True, 0.9, 0.1)
    q, fresh, age = link_step(L, B, 0.3, math.nan, np.array([9.0]), False, 0.9, 0.0)
    assert (q[0], fresh, age) == (2.0, True, pytest.approx(0.1))
    q, fresh, age = link_step(L, B, 0.6, math.nan, np.array([9.0]), False, 0.9, 0.0)
    assert (q[0], fresh) == (2.0, False) and int(L["stale"]) == 1
    assert age == pytest.approx(0.4)


def test_compiled_and_numpy_backends_agree() -> None:
    link = LinkSettings(delay_s=0.01, jitter_s=0.004, loss_probability=0.1, seed=3)
    runs = []
    for backend in ("numba", "numpy"):
        sc = _short("paper", 0.4, link=link)
        sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation,
                                                                    backend=backend))
        runs.append(armsync.simulate(sc))
    a, b = runs
    assert a.hardware["link"] == b.hardware["link"]
    for name in (*SIGNALS, "link_age_s"):
        np.testing.assert_allclose(a[name], b[name], rtol=1e-9, atol=1e-12, err_msg=name)


def test_a_50_ms_link_delay_runs_on_the_paper_unlike_a_50_ms_sensor_delay() -> None:
    paper = load_scenario("paper")
    sim = dataclasses.replace(paper.simulation, mode="sampled")
    link = armsync.simulate(dataclasses.replace(paper, simulation=sim,
                                                link=LinkSettings(delay_s=0.05)))
    sensor = armsync.simulate(dataclasses.replace(paper, simulation=sim,
                                                  sensors=SensorSettings(delay_s=0.05)))
    ideal = armsync.simulate(dataclasses.replace(paper, simulation=sim))
    assert link.status == "ok" and sensor.status != "ok"
    rms = compute_metrics(link)["errors"]["sync"]["position"]["rms"]
    rms0 = compute_metrics(ideal)["errors"]["sync"]["position"]["rms"]
    assert rms0 < rms < 1.05 * rms0  # 0.0840 m against 0.0831 m without a link


def test_the_link_table_is_read_and_checked() -> None:
    raw = resolve("paper")
    raw["simulation"] = {**raw.get("simulation", {}), "mode": "sampled"}
    sc = from_dict({**raw, "link": {"delay_s": 0.02, "jitter_s": 0.001, "rate_hz": 500}})
    assert sc.link == LinkSettings(delay_s=0.02, jitter_s=0.001, rate_hz=500.0)
    for table, match in (({"loss_probability": 1.0}, "link.loss_probability"),
                         ({"delay_s": -1}, "link.delay_s"),
                         ({"rate_hz": 300}, "link.rate_hz"),
                         ({"seed": -2}, "link.seed"),
                         ({"latency": 1}, "link.latency: unknown key")):
        with pytest.raises(InputError, match=match):
            from_dict({**raw, "link": table})
    with pytest.raises(ScenarioError, match="simulation.mode"):
        from_dict({**resolve("paper"), "simulation": {"mode": "continuous"},
                   "link": {"delay_s": 0.01}})
