"""Scenario files, validation, and invariants over every built-in scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import armsync
from armsync.config.files import ScenarioError, from_dict, load_scenario, resolve, to_toml
from armsync.config.redundancy import square
from tests.conftest import with_sim

#: Short horizon for invariants over all scenarios (covers the fast leader transient).
SHORT_T_END = 1.0


def test_builtins_are_listed_and_load() -> None:
    names = armsync.scenario_names()
    assert {"paper", "paper-torque-drive", "paper-approx-model"} <= set(names)
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name


def test_paper_scenario_has_the_papers_values() -> None:
    sc = load_scenario("paper")
    assert sc.leader.a1 == 1.0 and sc.follower.a1 == 1.2 and sc.follower.l1 == 0.5
    assert np.array_equal(sc.leader_control.K_p, 200 * np.eye(2))
    assert np.array_equal(sc.follower_control.K_d, 450 * np.eye(2))
    assert np.array_equal(sc.follower_control.Lambda, 0.1 * np.eye(2))
    assert sc.initial.x_v == (0.9, 0.0) and sc.simulation.mode == "continuous"
    assert load_scenario("paper-torque-drive").follower.drive == "torque"
    assert load_scenario("paper-approx-model").follower_control.friction_model == "zero"


@pytest.mark.parametrize("name", armsync.scenario_names())
def test_every_scenario_is_deterministic_and_finite(name: str) -> None:
    base = load_scenario(name)
    sampled_only = (base.realistic or base.recording is not None  # hardware, recorded leader
                    or not square(base))  # n != m arms (config_redundancy)
    modes = ("sampled",) if sampled_only else ("continuous", "sampled")
    for mode in modes:
        sc = with_sim(base, mode=mode, t_end=SHORT_T_END)
        a, b = armsync.simulate(sc), armsync.simulate(sc)
        assert a.status == "ok" and a.t.size == 1001
        for key in a.signals:
            if key in ("tau_m", "tau_m_cmd") and base.recording is not None:  # no leader plant
                assert np.all(np.isnan(a[key])), key
            else:
                assert np.all(np.isfinite(a[key])), key
            assert np.array_equal(a[key], b[key], equal_nan=True), key


def test_round_trip_through_toml(tmp_path: Path) -> None:
    sc = load_scenario("paper-approx-model")
    path = tmp_path / "s.toml"
    path.write_text(to_toml(sc))
    again = load_scenario(path)
    assert to_toml(again) == to_toml(sc)


def test_base_override(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('base = "paper"\nname = "mine"\n[virtual]\nL1 = [2.0, 3.0]\n')
    sc = load_scenario(path)
    assert np.array_equal(sc.virtual.L1, np.diag([2.0, 3.0]))
    assert np.array_equal(sc.virtual.L2, np.eye(2))


@pytest.mark.parametrize(("patch", "field"), [
    ({"virtual": {"L3": 1.0}}, "virtual.L3"),
    ({"colour": "red"}, "colour"),
    ({"follower_control": {"K_p": -1.0}}, "follower_control.K_p"),
    ({"follower_control": {"K_d": [[1.0, 2.0], [0.0, 1.0]]}}, "follower_control.K_d"),
    ({"leader_control": {"K_p": [1.0, 2.0, 3.0]}}, "leader_control.K_p"),
    ({"leader_control": {"K_d": "big"}}, "leader_control.K_d"),
    ({"initial": {"x_m": [3.0, 0.0]}}, "initial.x_m"),
    ({"initial": {"x": [0.5]}}, "initial.x"),
    ({"path": {"x_end": [2.5, 0.0]}}, "path"),
    ({"path": {"v_max": 0.01}}, "path.v_max"),
    ({"simulation": {"sample_rate_hz": 0.0}}, "simulation.sample_rate_hz"),
    ({"simulation": {"mode": "fast"}}, "simulation.mode"),
    ({"leader": {"a1": "one"}}, "leader.a1"),
    ({"follower": {"a2": -1.0}}, "follower.a2"),
    ({"leader": {"m_l1": 0.0, "m_l2": 0.0, "I_l1": 0.0, "I_l2": 0.0, "I_m1": 0.0, "I_m2": 0.0,
                 "m_m2": 0.0}}, "leader.m_l1"),
    ({"path": {"x_start": [0.2], "x_end": [0.1]}}, "path.x_start"),
    ({"path": {"x_start": "ab"}}, "path.x_start"),
    ({"path": {"t_c": "5"}}, "path.t_c"),
    ({"initial": {"z": [1e300, 1e300]}}, "initial.z"),
    ({"simulation": {"sample_rate_hz": 1e300}}, "simulation.sample_rate_hz"),
    ({"simulation": {"t_end": 0.0015}}, "simulation.t_end"),
])
def test_invalid_values_are_rejected_naming_the_field(patch: dict[str, object],
                                                      field: str) -> None:
    raw = resolve("paper")
    for key, value in patch.items():
        raw[key] = {**raw[key], **value} if isinstance(value, dict) and key in raw else value
    with pytest.raises(ScenarioError) as info:
        from_dict(raw)
    assert str(info.value).startswith(field), str(info.value)


def test_small_L2_warns_that_Vv_is_indefinite() -> None:
    raw = resolve("paper")
    raw["virtual"] = {"L1": 1.0, "L2": 0.2}
    with pytest.warns(UserWarning, match="V_v"):
        from_dict(raw)


def test_unknown_scenario_name() -> None:
    with pytest.raises(ScenarioError, match="neither a built-in"):
        load_scenario("no-such-scenario")


def test_base_file_is_relative_to_the_file_that_names_it(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    family = tmp_path / "family"
    family.mkdir()
    (family / "common.toml").write_text('base = "paper"\nname = "common"\n[virtual]\nL1 = 3.0\n')
    (family / "child.toml").write_text('base = "common.toml"\nname = "child"\n'
                                       '[virtual]\nL2 = 4.0\n')
    monkeypatch.chdir(tmp_path)  # not the files' directory
    sc = load_scenario(family / "child.toml")
    assert sc.name == "child"
    assert sc.virtual.L1[0][0] == 3.0 and sc.virtual.L2[0][0] == 4.0


def test_circular_base_is_refused(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text('base = "b.toml"\nname = "a"\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\nname = "b"\n')
    with pytest.raises(ScenarioError, match="circular"):
        load_scenario(tmp_path / "a.toml")


def test_the_schema_page_documents_every_field_of_every_table() -> None:
    """docs/scenarios.md names every key a scenario file accepts, under its own table."""
    import dataclasses
    import re

    from armsync.config.files import _HIDDEN, _TOP_KEYS, TABLES
    from armsync.models.pinocchio_arm import PinocchioArm

    page = (Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text()
    sections = re.split(r"^## ", page, flags=re.M)

    def section(table: str) -> str:
        found = [s for s in sections if f"`[{table}]`" in s.splitlines()[0]]
        assert found, f"docs/scenarios.md has no section for [{table}]"
        return found[0]

    missing = [key for key in _TOP_KEYS if f"`{key}`" not in section_top(sections)]
    tables = {**TABLES, "urdf arm": PinocchioArm}
    for table, cls in tables.items():
        text = section("leader" if table in ("leader", "follower", "urdf arm") else table)
        for f in dataclasses.fields(cls):
            if f.name in _HIDDEN or f.name.startswith("_") or not f.init:
                continue
            if f"`{f.name}`" not in text:
                missing.append(f"{table}.{f.name}")
    assert not missing, f"undocumented in docs/scenarios.md: {missing}"


def section_top(sections: list[str]) -> str:
    return next(s for s in sections if s.startswith("Top level"))
