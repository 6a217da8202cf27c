"""A follower whose model is wrong (issue 16): the controller's model, plant-only friction
and payload, the adaptive law (A1)-(A2), and the model-error sweep."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armsync import compute_metrics, simulate
from armsync.cli import main
from armsync.config.control import PLANAR2_ERROR_FIELDS
from armsync.config.files import ScenarioError, from_dict, resolve, to_toml
from armsync.fast import planar2 as fast
from armsync.live.controller import SyncController
from armsync.models.friction import coulomb_stribeck
from armsync.models.planar2 import Planar2

#: The independent implementation's case: the controller's link masses and inertias x 1.2.
HEAVIER = {"m_l1": 60.0, "m_l2": 60.0, "I_l1": 12.0, "I_l2": 12.0}


def _scenario(base: str = "paper", law: str = "paper", model: dict[str, Any] | None = None,
              adaptation: dict[str, Any] | None = None, mode: str = "sampled",
              **tables: dict[str, Any]) -> Any:
    raw = resolve(base)
    raw["simulation"] = {**raw.get("simulation", {}), "mode": mode}
    fc = {**raw["follower_control"], "law": law}
    if model is not None:
        fc["model"] = model
    if adaptation is not None:
        fc["adaptation"] = adaptation
    raw["follower_control"] = fc
    for name, values in tables.items():
        raw[name] = {**raw.get(name, {}), **values}
    return from_dict(raw)


def _sync(sc: Any) -> tuple[str, dict[str, Any]]:
    res = simulate(sc)
    return res.status, compute_metrics(res)["errors"]["sync"]["position"]


# -- models ---------------------------------------------------------------------------
def test_planar2_regressor_is_the_dynamics() -> None:
    arm = Planar2(a1=1.2, a2=1.2, m_p=7.0, d_p=0.05, I_p=0.2, F_c1=30.0, F_c2=12.0)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, dq, v, a = (rng.normal(size=2) for _ in range(4))
        Y, known = arm.regressor(q, dq, v, a)
        coulomb = [coulomb_stribeck(f, f, 0.0, arm.v_eps, w) for f, w in zip((30.0, 12.0), dq,
                                                                               strict=True)]
        expected = (arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, dq) @ v
                    + arm.friction_matrix(q) @ v + arm.gravity(q) + np.array(coulomb))
        np.testing.assert_allclose(Y @ arm.dynamic_parameters() + known, expected, rtol=1e-12,
                                   atol=1e-9)


def test_payload_at_the_tip_is_a_point_mass() -> None:
    arm, loaded = Planar2(a1=1.2, a2=1.2), Planar2(a1=1.2, a2=1.2, m_p=10.0)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 2)
        J = arm.jacobian(q)
        np.testing.assert_allclose(loaded.mass_matrix(q) - arm.mass_matrix(q), 10.0 * J.T @ J,
                                   atol=1e-9)
        np.testing.assert_allclose(loaded.gravity(q) - arm.gravity(q),
                                   J.T @ np.array([0.0, 10.0 * 9.81]), atol=1e-9)


def test_coulomb_and_stribeck_levels() -> None:
    assert coulomb_stribeck(5.0, 8.0, 0.1, 1e-3, 10.0) == pytest.approx(5.0, rel=1e-9)
    assert coulomb_stribeck(5.0, 8.0, 0.1, 1e-3, 0.01) == pytest.approx(
        5.0 + 3.0 * np.exp(-0.01), rel=1e-6)
    assert coulomb_stribeck(5.0, 8.0, 0.1, 1e-3, -10.0) == pytest.approx(-5.0, rel=1e-9)
    assert coulomb_stribeck(5.0, 5.0, 0.0, 0.0, 0.0) == 0.0


def test_coulomb_friction_holds_the_plant_against_a_small_torque() -> None:
    # gravity compensated, 20 N m more at each joint: friction of 50 N m holds the arm
    arm = Planar2(drive="torque", F_c1=50.0, F_c2=50.0, v_eps=1e-3)
    free = Planar2(drive="torque")
    q, dq = np.array([0.3, 1.2]), np.zeros(2)
    tau = arm.gravity(q) + 20.0
    held = fast.plant_rk4(arm.coeffs, q, dq, tau, 0.5, 1000)
    moved = fast.plant_rk4(free.coeffs, q, dq, tau, 0.5, 1000)
    assert np.max(np.abs(np.array(held[1]))) < 1e-3  # below the smoothing velocity
    assert np.max(np.abs(np.array(moved[1]))) > 0.1


# -- the controller's model -------------------------------------------------------------
def test_controller_model_overrides_the_follower_only() -> None:
    sc = _scenario(model=HEAVIER)
    assert sc.follower.m_l1 == 50.0 and sc.controller_follower.m_l1 == 60.0
    assert sc.controller_follower.I_l2 == 12.0 and sc.controller_follower.a1 == 1.2
    exact = _scenario()
    assert exact.controller_follower is exact.follower  # no table: the model is exact


def test_heavier_model_leaves_the_voltage_follower_off_and_the_torque_follower_singular() -> None:
    status, err = _sync(_scenario(model=HEAVIER))
    assert status == "ok"
    assert err["at_end"] == pytest.approx(0.1014, abs=2e-3)  # 2.4 mm with the exact model
    status, err = _sync(_scenario(model=HEAVIER, mode="continuous"))
    assert err["at_end"] == pytest.approx(0.1014, abs=2e-3)
    res = simulate(_scenario("paper-torque-drive", model=HEAVIER))
    assert res.status == "singular" and res.failure is not None and res.failure.t_s < 5.0


def test_drawn_model_error_is_reproducible_and_within_its_size() -> None:
    a = _scenario(model={"error": 0.3, "error_seed": 5}).controller_follower
    b = _scenario(model={"error": 0.3, "error_seed": 5}).controller_follower
    c = _scenario(model={"error": 0.3, "error_seed": 6}).controller_follower
    f = _scenario().follower
    ratios = np.array([getattr(a, k) / getattr(f, k) for k in PLANAR2_ERROR_FIELDS
                       if getattr(f, k) != 0])
    assert np.all(np.abs(ratios - 1.0) <= 0.3) and np.std(ratios) > 0.05
    assert a == b and a != c
    assert a.a1 == f.a1 and a.k_r1 == f.k_r1  # kinematics and gears are not perturbed


@pytest.mark.parametrize(("model", "adaptation", "mode", "field"), [
    ({"m_lx": 1.0}, None, "sampled", "follower_control.model.m_lx"),
    ({"m_l1": -1.0}, None, "sampled", "follower_control.model.m_l1"),
    ({"error": 1.5}, None, "sampled", "follower_control.model.error"),
    (None, {"gama": 1.0}, "sampled", "follower_control.adaptation.gama"),
    (None, {"bounds": [2.0, 3.0]}, "sampled", "follower_control.adaptation.bounds"),
    (None, {"feedforward": "yes"}, "sampled", "follower_control.adaptation.feedforward"),
    (None, {"gamma": [0.1, 0.2]}, "sampled", "follower_control.adaptation.gamma"),
    (None, {"gamma": -1.0}, "sampled", "follower_control.adaptation.gamma"),
    (None, {"sigma": "a"}, "sampled", "follower_control.adaptation.sigma"),
    ({"error_seed": -1}, None, "sampled", "follower_control.model.error_seed"),
    (None, None, "continuous", "follower_control.law"),
])
def test_bad_model_and_adaptation_tables_name_the_field(model: Any, adaptation: Any, mode: str,
                                                        field: str) -> None:
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        _scenario(law="adaptive", model=model, adaptation=adaptation, mode=mode)


def test_scenario_file_keeps_model_and_adaptation() -> None:
    import tomllib

    sc = _scenario(law="adaptive", model=HEAVIER, adaptation={"sigma": 0.1, "gamma": 0.2,
                                                              "feedforward": "virtual"})
    again = from_dict(tomllib.loads(to_toml(sc)))
    assert again.controller_follower == sc.controller_follower
    assert again.follower_control.adaptation == sc.follower_control.adaptation


# -- the adaptive law ------------------------------------------------------------------
def test_adaptive_law_without_adaptation_is_the_paper_law() -> None:
    a = simulate(_scenario(law="paper"))
    b = simulate(_scenario(law="adaptive", adaptation={"gamma": 0.0}))
    np.testing.assert_allclose(b["tau"], a["tau"], rtol=1e-9, atol=1e-6)
    np.testing.assert_array_equal(b["theta_hat"][-1], _scenario().follower.dynamic_parameters())


def test_adaptive_law_survives_the_heavier_model() -> None:
    status, paper = _sync(_scenario(model=HEAVIER))
    status_a, adaptive = _sync(_scenario(law="adaptive", model=HEAVIER))
    assert status == status_a == "ok"
    assert adaptive["at_end"] < paper["at_end"] / 3.0  # 0.032 m against 0.101 m
    assert adaptive["rms"] == pytest.approx(0.187, abs=0.01)  # worse than the paper's 0.123:
    assert paper["rms"] == pytest.approx(0.123, abs=0.01)  # Lambda = 0.1 (docs/robustness.md)
    res = simulate(_scenario("paper-torque-drive", law="adaptive", model=HEAVIER))
    assert res.status == "ok" and res.t_end_s == pytest.approx(30.0)


def test_estimates_stay_inside_the_box_on_the_paper_path() -> None:
    from armsync.control.params import follower_params

    sc = _scenario(law="adaptive", model=HEAVIER)
    theta = simulate(sc)["theta_hat"]
    P = follower_params(sc)[0]
    assert np.all((theta >= P["theta_lo"]) & (theta <= P["theta_hi"]))
    true = sc.follower.dynamic_parameters()[:8]
    rel = np.abs(theta[:, :8] - true) / true
    assert np.max(rel) < 1.5  # the gravity terms wander (G2 by up to 140 %): not exciting
    assert np.max(rel[-1, 4:6]) < 0.1  # and end near the truth once the leader rests


def test_estimates_converge_on_an_exciting_path() -> None:
    # exact reference (oracle feed-forward, diagnosis only) and a multi-sine leader
    sc = _scenario("paper-torque-drive", law="adaptive", model=HEAVIER,
                   adaptation={"gamma": [1.0, 0.1, 0.1], "feedforward": "oracle"},
                   virtual={"L1": 20.0, "L2": 100.0},
                   follower_control={"Lambda": 2.0})
    ctl, c_p = SyncController(sc), sc.follower.coeffs

    def q_m(t: float) -> np.ndarray:
        return np.array([-0.3 + 0.5 * np.sin(0.9 * t) + 0.2 * np.sin(2.3 * t),
                         1.6 + 0.6 * np.sin(1.3 * t + 0.5) + 0.2 * np.sin(3.1 * t)])

    def dq_m(t: float) -> np.ndarray:
        return np.array([0.45 * np.cos(0.9 * t) + 0.46 * np.cos(2.3 * t),
                         0.78 * np.cos(1.3 * t + 0.5) + 0.62 * np.cos(3.1 * t)])

    q, dq = sc.follower.inverse_kinematics(sc.leader.fk(q_m(0.0))), np.zeros(2)
    ctl.reset(q_v=q_m(0.0))
    true, start = sc.follower.dynamic_parameters()[:8], ctl.state[0]["theta"][:8].copy()
    for k in range(120_000):
        t = k * 1e-3
        tau = ctl.command(t, q_m(t), q, dq, sc.leader.jacobian(q_m(t)) @ dq_m(t)).copy()
        q, dq = (np.array(v) for v in fast.plant_rk4(c_p, q, dq, tau, 1e-3, 2))
    rel = np.abs(ctl.theta_hat[:8] - true) / true
    assert np.max(np.abs(start - true) / true) > 0.17
    assert np.max(rel) < 0.08 and np.median(rel) < 0.02


# -- the study -------------------------------------------------------------------------
def test_model_error_sweep_writes_the_robustness_table(tmp_path: Path) -> None:
    sweep = tmp_path / "me.toml"
    sweep.write_text('''name = "me"
base = "paper-torque-drive"
[overrides]
"simulation.mode" = "sampled"
"simulation.t_end" = 8.0
[grid]
"follower_control.law" = ["paper", "adaptive"]
"follower_control.model.error" = [0.0, 0.3]
"follower_control.model.error_seed" = [0, 1]
''')
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    md = (tmp_path / "out" / "robustness.md").read_text()
    assert (tmp_path / "out" / "robustness.png").stat().st_size > 10_000
    rows = [line for line in md.splitlines() if line.startswith("| torque |")]
    assert len(rows) == 4 + 2  # 2 laws x 2 sizes, then the breaking points of 2 laws
    breaks = {r.split("|")[4].strip(): r.split("|")[5].strip() for r in rows[4:]}
    assert breaks["adaptive"] == "none up to the largest"
    assert breaks["paper"] == "30%"  # the torque-drive paper law goes singular
    points = sorted((tmp_path / "out" / "points").glob("*.json"))
    assert len(points) == 8
    assert main(["report", str(tmp_path / "out")]) == 0  # the sweep's page shows the figure
    page = (tmp_path / "out" / "report.html").read_text()
    assert "robustness.png" in page and page.count("data:image/png;base64,") >= 1
    assert {json.loads(p.read_text())["status"] for p in points} >= {"ok", "singular"}


@pytest.mark.parametrize("extra", [20.0, 80.0])
def test_ode_and_mujoco_plants_agree_on_coulomb_friction_and_payload(extra: float) -> None:
    # gravity compensated, `extra` N m more: 20 stays below the Coulomb levels, 80 slides
    from armsync.engines.plants import MujocoPlant, OdePlant, planar2_mjcf

    arm = Planar2(a1=1.2, a2=1.2, drive="torque", F_c1=50.0, F_c2=30.0, v_eps=1e-3, m_p=10.0,
                  d_p=0.1, I_p=0.5)
    q0 = np.array([0.3, 1.2])
    ode = OdePlant(arm, q0, np.zeros(2), 10)
    mj = MujocoPlant(planar2_mjcf(arm, 1e-4, "RK4"), q0, np.zeros(2), "follower")
    for _ in range(1000):
        ode.step(arm.gravity(ode.q) + extra, 1e-3)
        mj.step(arm.gravity(mj.q) + extra, 1e-3)
    if extra < 30.0:
        assert np.max(np.abs(ode.q - q0)) < 2e-3 and np.max(np.abs(mj.q - q0)) < 2e-3
    else:
        assert ode.q[1] - q0[1] > 0.4
        np.testing.assert_allclose(mj.q - q0, ode.q - q0, atol=2e-3)
        np.testing.assert_allclose(mj.dq, ode.dq, rtol=0.05, atol=5e-3)


def test_mujoco_plant_refuses_a_stribeck_peak() -> None:
    with pytest.raises(ScenarioError, match=r"follower\.v_s"):
        _scenario("paper-mujoco", follower={"F_c1": 5.0, "F_s1": 8.0, "v_s": 0.1})


def test_urdf_adaptive_law_runs_on_pinocchio_regressor() -> None:
    def ur(law: str, gamma: Any) -> Any:
        raw = resolve("ur5-to-ur10")
        raw["simulation"] = {**raw.get("simulation", {}), "mode": "sampled", "t_end": 1.0}
        raw["follower_control"] = {**raw["follower_control"], "law": law,
                                   "model": {"mass_scale": 1.2},
                                   "adaptation": {"gamma": gamma}}
        return simulate(from_dict(raw))

    paper, frozen, adaptive = ur("paper", 0.0), ur("adaptive", 0.0), ur("adaptive", 0.1)
    np.testing.assert_allclose(frozen["tau"], paper["tau"], rtol=1e-7, atol=1e-6)
    assert adaptive.status == "ok" and adaptive["theta_hat"].shape[1] == 60
    assert not np.allclose(adaptive["theta_hat"][-1], adaptive["theta_hat"][0])


@pytest.mark.parametrize("law", ["paper", "adaptive"])
def test_lyapunov_derivative_with_a_wrong_model_matches_the_run(law: str) -> None:
    # (30) with the model-error term s_q^T (tau - tau*), plus V_theta for the adaptive law
    from armsync.analysis.lyapunov import lyapunov_along

    res = simulate(_scenario(law=law, model=HEAVIER, follower_control={"Lambda": 1.0}))
    L = lyapunov_along(res)
    w = (res.t > 1.0) & (res.t < 29.0)
    scale = np.max(np.abs(L.dV_e_numeric[w]))
    assert np.max(np.abs(L.dV_e - L.dV_e_numeric)[w]) < 5e-3 * scale
    assert np.median(np.abs(L.dV_e - L.dV_e_numeric)[w]) < 1e-5 * scale
    assert (L.V_theta is None) == (law == "paper")


def test_ode_and_mujoco_plants_stop_at_a_joint_limit() -> None:
    from armsync.engines.plants import MujocoPlant, OdePlant, planar2_mjcf

    arm = Planar2(a1=1.2, a2=1.2, drive="torque", q2_max=1.5, q1_min=-1.0)
    q0, push = np.array([0.3, 1.2]), np.array([0.0, 200.0])
    ode = OdePlant(arm, q0, np.zeros(2), 10)
    mj = MujocoPlant(planar2_mjcf(arm, 1e-4, "RK4"), q0, np.zeros(2), "follower")
    for _ in range(2000):
        ode.step(arm.gravity(ode.q) + push, 1e-3)
        mj.step(arm.gravity(mj.q) + push, 1e-3)
    for plant in (ode, mj):
        assert plant.q[1] == pytest.approx(1.5, abs=3e-3) and abs(plant.dq[1]) < 1e-3
    assert ode.q[1] - 1.5 == pytest.approx(200.0 / arm.k_limit, rel=0.05)  # the spring
    np.testing.assert_allclose(mj.q, ode.q, atol=3e-3)
    free = fast.plant_rk4(Planar2(a1=1.2, a2=1.2, drive="torque").coeffs, q0, np.zeros(2),
                          arm.gravity(q0) + push, 2.0, 4000)
    assert free[0][1] > 1.7  # without the stop the joint goes on


def test_compiled_adaptive_law_equals_the_numpy_one() -> None:
    runs = {backend: simulate(_scenario(law="adaptive", model={"error": 0.3, "error_seed": 2},
                                        simulation={"t_end": 2.0, "backend": backend},
                                        follower={"F_c1": 5.0, "m_p": 3.0}))
            for backend in ("numba", "numpy")}
    np.testing.assert_allclose(runs["numba"]["tau"], runs["numpy"]["tau"], rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(runs["numba"]["theta_hat"], runs["numpy"]["theta_hat"],
                               rtol=1e-9, atol=1e-9)
    assert not np.allclose(runs["numba"]["theta_hat"][-1], runs["numba"]["theta_hat"][0])


def test_coulomb_levels_are_adapted_inside_their_bound() -> None:
    unknown = {**HEAVIER, "F_c1": 0.0, "F_c2": 0.0}
    sc = _scenario("paper-torque-drive", law="adaptive", model=unknown,
                   adaptation={"friction_bound": 50.0}, follower={"F_c1": 20.0, "F_c2": 20.0},
                   follower_control={"Lambda": 1.0})
    res = simulate(sc)
    coulomb = res["theta_hat"][:, 8:]
    assert res.status == "ok" and np.all((coulomb >= 0.0) & (coulomb <= 50.0))
    assert coulomb[-1, 0] > 1.0  # moves towards the plant's 20 N m (slowly, gamma = 0.01)
    off = _scenario("paper-torque-drive", law="adaptive", model=unknown,
                    follower={"F_c1": 20.0, "F_c2": 20.0}, follower_control={"Lambda": 1.0})
    assert np.all(simulate(off)["theta_hat"][:, 8:] == 0.0)  # friction_bound 0: not adapted
