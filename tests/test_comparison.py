"""Leader-velocity sources: a known sine recovered within a bandwidth bound; the comparison."""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from armsync.cli import main
from armsync.config.files import load_scenario
from armsync.control.estimators import Estimator
from armsync.engines.simulator import simulate
from armsync.errors import InputError
from armsync.models import Planar2
from armsync.studies.comparison import CONDITIONS, is_random, jobs_of, variant

#: Sample period [s], observer bandwidth [rad/s] and the sine's frequency [rad/s].
H = 1e-3
OMEGA = 20.0
SINE = 1.0


def sine_run(name: str) -> float:
    """Largest velocity error after the transient, relative to the largest true speed.

    The leader's joints follow q = q0 + 0.3 sin(SINE t); the estimator sees x_m = d(q).
    """
    arm = Planar2()
    q0 = np.array([0.3, 1.5])
    ts = np.arange(0, 20.0, H)
    est = Estimator(name, OMEGA, arm.fk(q0))  # type: ignore[arg-type]
    worst, vmax = 0.0, 0.0
    for t in ts:
        q = q0 + 0.3 * np.sin(SINE * t)
        dq = 0.3 * SINE * np.cos(SINE * t) * np.ones(2)
        v_true = arm.jacobian(q) @ dq
        _, v, _ = est.update(float(t), arm.fk(q), v_true)
        if t > 10.0 / OMEGA + 1.0:
            worst = max(worst, float(np.linalg.norm(v - v_true)))
            vmax = max(vmax, float(np.linalg.norm(v_true)))
    return worst / vmax


def test_dirty_derivative_within_its_first_order_bound() -> None:
    # v_hat = omega s / (s + omega) x: relative error |s / (s + omega)| <= SINE / OMEGA at the
    # fundamental; x_m = d(q) has harmonics up to about 3 SINE, hence the factor 3
    assert sine_run("dirty-derivative") <= 3 * SINE / OMEGA


def test_high_gain_observer_within_its_second_order_bound() -> None:
    # (s + omega)^3 observer: velocity error transfer s^2 (s + 3 omega) / (s + omega)^3,
    # about 3 (SINE / OMEGA)^2; harmonics and forward Euler (omega h = 0.02) add a factor 3
    assert sine_run("high-gain-observer") <= 3 * 3 * (SINE / OMEGA) ** 2 + 3 * OMEGA * H


def test_finite_difference_within_half_a_sample_of_acceleration() -> None:
    # backward difference: error about h / 2 |a|, relative h / 2 * (harmonic frequency)
    assert sine_run("finite-difference") <= 0.5 * H * 3 * SINE * 1.5


def test_oracle_acceleration_is_first_order_in_the_sample_period() -> None:
    """The oracle's a_ref, the backward difference of the true velocity, lags by h / 2."""
    arm = Planar2()
    q0 = np.array([0.3, 1.5])
    ts = np.arange(0, 5.0, H)
    est = Estimator("oracle", OMEGA, arm.fk(q0))
    a_err, a_true_all = [], []
    for t in ts:
        q = q0 + 0.3 * np.sin(SINE * t)
        dq = 0.3 * SINE * np.cos(SINE * t) * np.ones(2)
        ddq = -0.3 * SINE**2 * np.sin(SINE * t) * np.ones(2)
        a_true = arm.jacobian(q) @ ddq + arm.jacobian_dot(q, dq) @ dq
        _, _, a = est.update(float(t), arm.fk(q), arm.jacobian(q) @ dq)
        a_true_all.append(a_true)
        a_err.append(a - a_true)
    a_true_all, a_err = np.array(a_true_all), np.array(a_err)
    jerk = np.max(np.abs(np.diff(a_true_all, axis=0))) / H
    # the first sample has no difference yet (a = 0); afterwards |a - a_true| <= h/2 |jerk|
    assert np.max(np.abs(a_err[1:])) <= 0.5 * H * jerk * 1.01
    assert np.max(np.abs(a_err[1:])) >= 0.25 * H * jerk  # and it is a real lag, not exact


def test_estimator_rejects_the_virtual_manipulator_name() -> None:
    with pytest.raises(ValueError, match="velocity_source"):
        Estimator("virtual-manipulator", 1.0, np.zeros(2))


@pytest.mark.slow
def test_comparison_runs_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    assert main(["compare", "paper", "--out", str(out), "--seeds", "2", "--t-end", "6",
                 "--conditions", "ideal", "noise-1e-4", "--sources", "virtual-manipulator",
                 "finite-difference", "high-gain-observer", "--workers", "2", "--quiet"]) == 0
    with (out / "comparison.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * (1 + 2)  # ideal has no randomness: one run per source
    assert sorted(r["seed"] for r in rows if r["condition"] == "ideal") == ["0"] * 3
    assert set(rows[0]) >= {"source", "condition", "seed", "sync_rms_m", "sync_peak_m",
                            "velocity_rms_mps", "torque_rms_Nm", "torque_tv_Nm_per_s",
                            "status"}
    assert all(r["status"] == "ok" for r in rows)
    fd = [float(r["torque_tv_Nm_per_s"]) for r in rows if r["source"] == "finite-difference"
          and r["condition"] == "noise-1e-4"]
    vm = [float(r["torque_tv_Nm_per_s"]) for r in rows if r["source"] == "virtual-manipulator"
          and r["condition"] == "noise-1e-4"]
    assert min(fd) > 3 * max(vm)  # differentiating noise chatters; the virtual one filters
    md = (out / "comparison.md").read_text()
    assert "**" in md and (out / "comparison.png").exists()
    assert "| source | ideal (n = 1) | noise-1e-4 (n = 2) |" in md
    same_seed = [r for r in rows if r["seed"] == "0" and r["condition"] == "noise-1e-4"]
    assert len({r["sync_rms_m"] for r in same_seed}) == 3
    assert not math.isnan(float(rows[0]["sync_rms_m"]))


#: The conditions whose sensors or link draw from the seed's random stream.
RANDOM_CONDITIONS = {"noise-1e-5", "noise-1e-4", "noise-1e-3", "drops-10%", "drops-50%",
                     "jitter-0.5ms", "link-jitter-5ms", "link-loss-10%"}


def test_only_noise_drops_and_jitter_repeat_over_seeds() -> None:
    assert {c for c in CONDITIONS if is_random(c)} == RANDOM_CONDITIONS
    sc = load_scenario("paper")
    jobs = jobs_of(sc, ["virtual-manipulator", "oracle"], list(CONDITIONS), 3)
    for c in CONDITIONS:
        seeds = [seed for _, source, cond, seed in jobs if cond == c and source == "oracle"]
        assert seeds == ([0, 1, 2] if c in RANDOM_CONDITIONS else [0]), c
    # 70 runs, not 114: 11 conditions run once (8 of [sensors], 3 link delays)
    assert len(jobs) == 2 * (3 * 8 + 11 * 1)
    with pytest.raises(InputError, match="condition: unknown 'fog'"):
        jobs_of(sc, ["oracle"], ["fog"], 2)


@pytest.mark.parametrize("condition", ["quantized-2^14", "delay-5ms", "noise-1e-4",
                                       "link-delay-10ms", "link-loss-10%"])
def test_a_condition_without_randomness_gives_one_run_for_every_seed(condition: str) -> None:
    """What makes one run enough: another seed gives the same run, bit for bit."""
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, t_end=0.5))
    a, b = (simulate(variant(sc, "finite-difference", condition, seed)) for seed in (0, 1))
    same = np.array_equal(a["tau"], b["tau"])
    assert same == (condition not in RANDOM_CONDITIONS)


@pytest.mark.parametrize("extra", [(), ("--bandwidths", "1")])
@pytest.mark.parametrize(("option", "twice", "other"), [
    ("--conditions", ["ideal", "ideal"], ["--sources", "oracle"]),
    ("--sources", ["oracle", "virtual-manipulator", "oracle"], ["--conditions", "ideal"]),
])
def test_a_repeated_condition_or_source_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: tuple[str, ...], option: str,
        twice: list[str], other: list[str]) -> None:
    """Issue 29 item 28: `--conditions ideal ideal` wrote every row twice."""
    out = tmp_path / "cmp"
    assert main(["compare", "paper", "--out", str(out), "--t-end", "6", "--seeds", "1", option,
                 *twice, *other, *extra, "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{option}: {twice[0]!r} is given more than once" in err
    assert "Traceback" not in err and not out.exists()  # refused before anything ran
