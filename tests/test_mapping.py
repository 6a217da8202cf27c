"""The ``[mapping]`` table: the leader's operational space mapped onto the follower's."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from armsync.analysis.metrics import compute_metrics, error_norm, follower_view
from armsync.cli import main
from armsync.config import Scenario
from armsync.config.files import ScenarioError, from_dict, load_scenario, resolve
from armsync.engines.simulator import simulate
from armsync.live.controller import SyncController
from armsync.models.mapping import map_record, map_reference
from armsync.results.result import Result

DOUBLED = """base = "paper"
name = "paper-doubled"
[follower]
a1 = 2.0
a2 = 2.0
[mapping]
scale = 2.0
[initial]
x = [1.0, 1.0]
[simulation]
mode = "sampled"
"""


def _scenario(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _with(base: str, **tables: dict[str, object]) -> Scenario:
    raw = resolve(base)
    for key, value in tables.items():
        raw[key] = {**raw.get(key, {}), **value}
    return from_dict(raw)


@pytest.fixture(scope="module")
def doubled(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    return load_scenario(_scenario(tmp_path_factory.mktemp("m"), DOUBLED))


@pytest.fixture(scope="module")
def doubled_run(doubled: Scenario) -> Result:
    return simulate(doubled)


def test_the_map_and_its_derivatives_on_a_smooth_path() -> None:
    s, yaw, o = np.array([2.0, 0.5, 1.5]), 0.3, np.array([0.1, -0.2, 0.3])
    c, sn = math.cos(yaw), math.sin(yaw)
    SR = np.diag(s) @ np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    A = np.eye(6)
    A[:3, :3] = SR
    P = map_record(A, np.r_[o, yaw, 0.0, 0.0], True)[0]
    w = np.array([0.7, 1.1, 0.4, 0.9, 1.3, 0.5])

    def x(t: float) -> np.ndarray:
        return np.sin(w * t)

    def dx(t: float) -> np.ndarray:
        return w * np.cos(w * t)

    def ddx(t: float) -> np.ndarray:
        return -w * w * np.sin(w * t)

    t, h = 0.8, 1e-5
    y, dy, ddy = map_reference(P, x(t), dx(t), ddx(t))
    assert np.allclose(y[:3], SR @ x(t)[:3] + o, rtol=0, atol=1e-15)
    assert np.allclose(y[3:], x(t)[3:] + [yaw, 0.0, 0.0], rtol=0, atol=1e-15)
    fd = (map_reference(P, x(t + h), dx(t + h), ddx(t + h))[0]
          - map_reference(P, x(t - h), dx(t - h), ddx(t - h))[0]) / (2 * h)
    assert np.max(np.abs(fd - dy)) < 1e-9
    fd2 = (map_reference(P, x(t + h), dx(t + h), ddx(t + h))[1]
           - map_reference(P, x(t - h), dx(t - h), ddx(t - h))[1]) / (2 * h)
    assert np.max(np.abs(fd2 - ddy)) < 1e-9
    off = map_record(A, np.zeros(6), False)[0]  # identity: the inputs themselves
    ins = (x(t), dx(t), ddx(t))
    assert all(a is b for a, b in zip(map_reference(off, *ins), ins, strict=True))


def test_a_doubled_follower_with_scale_2_synchronizes(doubled_run: Result) -> None:
    r = doubled_run
    assert r.status == "ok"
    m = compute_metrics(r)
    sync = m["errors"]["sync"]["position"]
    # x - 2 x_m at the end of 30 s: 1.2 mm (the paper's own follower: Lambda = 0.1)
    assert sync["at_end"] < 2e-3
    assert sync["at_25"] < 2e-2
    assert np.max(np.abs(r["x"][-1] - 2.0 * r["x_m"][-1])) < 2e-3
    # the unmapped leader is far: the follower moves in the doubled workspace
    assert np.linalg.norm(r["x"][-1] - r["x_m"][-1]) > 0.2
    # the law's e = x - map(x_v) is what the metrics call coordination (one function)
    view = follower_view(r)
    assert np.max(np.abs(np.linalg.norm(r["e"], axis=1)
                         - error_norm(view, "x", "x_v"))) < 1e-12


def test_reach_default_scale_and_offset() -> None:
    sc = _with("paper", mapping={"default": "reach"})
    wm = sc.workspace_map
    assert wm.scale == pytest.approx((1.2, 1.2), abs=1e-15)  # (1.2 + 1.2) / (1 + 1)
    assert wm.offset == pytest.approx((0.5 - 1.2 * 0.7, 0.5 - 1.2 * 0.2), abs=1e-15)
    sc = _with("paper", mapping={"default": "reach", "scale": 1.1})
    assert sc.workspace_map.offset == pytest.approx((0.5 - 1.1 * 0.7, 0.5 - 1.1 * 0.2))


def test_compiled_and_numpy_agree_with_a_mapping(doubled: Scenario) -> None:
    raw = resolve("paper")
    raw.update({"follower": {**raw["follower"], "a1": 2.0, "a2": 2.0},
                "mapping": {"scale": [2.0, 1.8], "offset": [0.05, -0.02], "rotation": 0.1},
                "initial": {**raw["initial"], "x": [1.0, 1.0]},
                "simulation": {**raw["simulation"], "mode": "sampled", "t_end": 2.0}})
    a = simulate(from_dict({**raw, "simulation": {**raw["simulation"], "backend": "numba"}}))
    b = simulate(from_dict({**raw, "simulation": {**raw["simulation"], "backend": "numpy"}}))
    assert a.status == b.status == "ok"
    for name in ("x", "tau", "e", "x_v"):
        assert np.allclose(a[name], b[name], rtol=1e-9, atol=1e-9), name


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_sync_controller_with_a_mapping_gives_the_simulators_torque(
        doubled: Scenario, doubled_run: Result, backend: str) -> None:
    r = doubled_run
    ctrl = SyncController(doubled, backend)  # type: ignore[arg-type]
    for k in range(300):
        tau = ctrl.step(float(r.t[k]), r["q_m"][k], r["q"][k], r["dq"][k])
        assert np.allclose(tau, r["tau"][k], rtol=1e-10, atol=1e-9 * np.max(np.abs(r["tau"][k]))
                           ), k


@pytest.mark.parametrize(("table", "field"), [
    ("scale = -2.0", "mapping.scale"),
    ("scale = [1.0, 2.0, 3.0]", "mapping.scale"),
    ("offset = [0.1]", "mapping.offset"),
    ("rotation = [0.1, 0.2, 0.0]", "mapping.rotation"),
    ('default = "bigger"', "mapping.default"),
    ("shear = 1.0", "mapping.shear"),
])
def test_bad_mapping_tables_are_exit_2_naming_the_field(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], table: str, field: str) -> None:
    path = _scenario(tmp_path, f'base = "paper"\n[mapping]\n{table}\n')
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        load_scenario(path)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert field in capsys.readouterr().err


def test_a_mapped_path_outside_the_follower_is_refused() -> None:
    with pytest.raises(ScenarioError, match="follower arm's workspace"):
        _with("paper", mapping={"scale": 5.0})


@pytest.mark.parametrize("source", ["dirty-derivative", "high-gain-observer"])
def test_other_velocity_sources_take_the_mapping(doubled: Scenario, source: str) -> None:
    """The estimators' reference is mapped as the virtual manipulator's (one map_reference)."""
    fc = dataclasses.replace(doubled.follower_control, velocity_source=source)
    sc = dataclasses.replace(doubled, follower_control=fc,
                             simulation=dataclasses.replace(doubled.simulation, t_end=3.0))
    r = simulate(sc)
    assert r.status == "ok"
    # the law's e is x minus the MAPPED estimate (x_v records the estimate, leader space)
    view = follower_view(r)
    assert np.max(np.abs(np.linalg.norm(r["e"], axis=1) - error_norm(view, "x", "x_v"))) < 1e-12
    assert np.max(np.abs(error_norm(view, "x", "x_v") - error_norm(r, "x", "x_v"))) > 0.3
    sync = error_norm(view, "x", "x_m")
    assert sync[-1] < 0.85 * sync[0]  # and it closes on the mapped leader (Lambda = 0.1)
