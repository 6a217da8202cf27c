"""The Rodriguez-Angeles & Nijmeijer leader observer (source ``rodriguez-nijmeijer``).

Its estimate on a known joint trajectory (exact, and within the bound of its linear error
dynamics when the leader's torque is unknown), its gain rule against the docs, a paper run
compiled and in numpy, and ``armsync compare`` picking it up.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.config import SOURCES
from armsync.config.files import load_scenario
from armsync.control.estimators import bandwidth_of, new_estimator
from armsync.control.rn_observer import (
    DEFAULT_LEADER_TORQUE,
    LEADER_TORQUES,
    RNObserver,
    new_rn_observer,
    rn_gains,
)
from armsync.errors import InputError
from armsync.models.base import arm_dynamics
from armsync.studies.comparison import compare, jobs_of

DOCS = Path(__file__).resolve().parents[1] / "docs"
H = 1e-3  # the paper's controller period [s]
Q0, AMP, FREQ = np.array([0.3, 1.2]), np.array([0.2, -0.3]), np.array([1.5, 2.0])


def _truth(arm: object, t: float) -> tuple[np.ndarray, ...]:
    """``(q, dq, tau, d)`` of the sine ``q0 + A sin(w t)``; ``d = ddq + M^-1 C dq``."""
    q = Q0 + AMP * np.sin(FREQ * t)
    dq, ddq = AMP * FREQ * np.cos(FREQ * t), -AMP * FREQ**2 * np.sin(FREQ * t)
    _, _, _, M, C, F, g = arm_dynamics(arm, q, dq)
    return q, dq, M @ ddq + C @ dq + F @ dq + g, ddq + np.linalg.solve(M, C @ dq)


def _late_error(leader_torque: str, B: float, t_end: float = 8.0) -> tuple[float, float]:
    """Largest ``|dq_hat - dq|`` over ``[3, t_end]`` s, and the largest ``|d|`` seen."""
    arm = load_scenario("paper").leader
    ob = RNObserver(arm, B, _truth(arm, 0.0)[0], leader_torque)
    err, d_max = 0.0, 0.0
    for t in np.arange(0.0, t_end, H):
        q, dq, tau, d = _truth(arm, t)
        dq_hat = ob.update(t, q, tau)[3]
        d_max = max(d_max, float(np.abs(d).max()))
        if t >= 3.0:
            err = max(err, float(np.abs(dq_hat - dq).max()))
    return err, d_max


def test_estimate_is_exact_up_to_the_sampling_when_the_torque_is_known() -> None:
    # the leader's own command ("commanded", outside the scheme's premise) and its exact
    # model: what is left is forward Euler at 1 kHz, O(h) of a 0.6 rad/s velocity
    for B in (1.0, 5.0, 20.0):
        err, _ = _late_error("commanded", B)
        assert err < 1e-3, (B, err)


@pytest.mark.parametrize("B", [5.0, 20.0])
def test_estimate_error_is_within_the_bound_of_the_linear_error_dynamics(B: float) -> None:
    # unknown torque, the default: the error obeys q~'' + 2B q~' + B^2 q~ = d (+ the small
    # mismatch of C at the estimate); the velocity error is q~', the impulse response of
    # s/(s+B)^2 has L1 norm 2/(e B), so |q~'| <= 2/(e B) sup|d| once the start has decayed
    err, d_max = _late_error(DEFAULT_LEADER_TORQUE, B)
    assert err <= 2.0 / (math.e * B) * d_max, (err, d_max)
    assert err > 0.01 * 2.0 / (math.e * B) * d_max  # the unknown input is felt


def test_unknown_gravity_and_drive_friction_cost_more_than_b_squared_buys() -> None:
    # leaving the voltage drive's damping F (M^-1 F up to 175 1/s) in the observer's model
    # while the torque that overcomes it is unknown: ~50x the error of the default at 20 rad/s
    default, _ = _late_error("gravity-friction", 20.0)
    gravity, _ = _late_error("gravity", 20.0)
    assert gravity > 20 * default


def test_gain_rule_places_both_poles_at_minus_B_and_the_docs_say_so() -> None:
    for B in (0.5, 1.0, 7.0):
        L_p1, L_p2 = rn_gains(B)
        assert (L_p1, L_p2) == (2.0 * B, B * B)
        poles = np.linalg.eigvals(np.array([[-L_p1, 1.0], [-L_p2, 0.0]]))
        assert np.allclose(poles, -B, atol=1e-6 * B)
    sc = load_scenario("paper")
    assert bandwidth_of(sc.virtual.L2) == 1.0
    for page in ("equations.md", "realistic.md", "assumptions.md"):
        text = (DOCS / page).read_text("utf-8")
        assert "L_p1 = 2B" in text and "L_p2 = B²" in text, page


def test_bad_options_are_input_errors() -> None:
    with pytest.raises(InputError, match="leader_torque"):
        new_rn_observer(1.0, np.zeros(2), "guess")
    with pytest.raises(InputError, match="rn_observer"):
        new_estimator("rodriguez-nijmeijer", 1.0, np.zeros(2))
    assert LEADER_TORQUES[0] == DEFAULT_LEADER_TORQUE


def _paper_run(backend: str, t_end: float) -> armsync.Result:
    sc = load_scenario("paper")
    fc = dataclasses.replace(sc.follower_control, velocity_source="rodriguez-nijmeijer")
    sim = dataclasses.replace(sc.simulation, mode="sampled", t_end=t_end, backend=backend)
    return armsync.simulate(dataclasses.replace(sc, follower_control=fc, simulation=sim))


def test_paper_run_compiled_equals_numpy() -> None:
    fast, slow = _paper_run("numba", 2.0), _paper_run("numpy", 2.0)
    assert fast.status == slow.status == "ok"
    for name in ("tau", "dx_v", "x"):
        scale = float(np.abs(slow[name]).max())
        assert np.abs(fast[name] - slow[name]).max() <= 1e-10 * scale, name
    # the observer starts at rest on the leader's measured position: v_ref(0) = 0
    assert np.all(fast["dx_v"][0] == 0.0) and np.all(fast["x_v"][0] == fast["x_m"][0])


def test_compare_picks_it_up() -> None:
    sc = load_scenario("paper")
    jobs = jobs_of(sc, SOURCES, ["ideal"], 1)
    assert ("rodriguez-nijmeijer", "ideal") in {(j[1], j[2]) for j in jobs}
    short = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, t_end=6.0))
    rows = compare(short, sources=["rodriguez-nijmeijer", "dirty-derivative"],
                   conditions=["ideal"], seeds=1)
    rn, dd = rows
    assert rn["source"] == "rodriguez-nijmeijer" and rn["status"] == "ok"
    # a different source from the dirty derivative at the same bandwidth (its own numbers)
    assert rn["velocity_rms_mps"] != pytest.approx(dd["velocity_rms_mps"], rel=1e-3)
    assert 0.0 < rn["sync_rms_m"] < 0.5
