"""Units in the column names, pandas/xarray export, load_result, Parquet time series."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import armsync
from armsync.cli import main
from armsync.config import Scenario
from armsync.errors import InputError
from armsync.models.pinocchio_arm import PinocchioArm
from armsync.outputs.animate import frame_count
from armsync.outputs.run_dir import save_result
from armsync.results.result import SIGNALS, Failure, Result
from armsync.results.timeseries import read_timeseries, timeseries_columns
from armsync.results.units import signal_unit, split_label
from tests.conftest import with_sim
from tests.test_pinocchio_arm import planar2_urdf

#: The CSV keeps 12 significant digits (``%.12g``): relative error <= 5e-13 per value.
CSV_RTOL = 1e-9
#: A short paper run: 501 samples at 1 kHz.
T_END = 0.5


@pytest.fixture(scope="module")
def short(paper: Scenario) -> Result:
    result = armsync.simulate(with_sim(paper, t_end=T_END))
    assert result.status == "ok" and result.t.size == 501
    return result


def with_signals(result: Result, **extra: np.ndarray) -> Result:
    return dataclasses.replace(result, signals={**result.signals, **extra})


def zeros_result(sc: Scenario, failure: Failure | None = None) -> Result:
    """A 6-DOF result of zeros but one known signal, for the pose-zyx export."""
    t = np.arange(11) / 1000.0
    sig = {name: np.zeros((t.size, 6)) for name in SIGNALS}
    sig["x_m"][:, 3] = np.linspace(0.0, 1.0, t.size)
    status = "ok" if failure is None else "diverged"
    return Result(sc, t, sig, status, failure, 0.25)  # type: ignore[arg-type]


def test_planar_columns_carry_their_units(short: Result) -> None:
    r = with_signals(short, theta_hat=np.ones((short.t.size, 3)),
                     cond_J=np.ones((short.t.size, 1)))
    cols = timeseries_columns(r)
    assert cols[:5] == ["t [s]", "x_d_1 [m]", "x_d_2 [m]", "dx_d_1 [m/s]", "dx_d_2 [m/s]"]
    for col in ("e_v_2 [m]", "z_1 [m s]", "s_1 [m/s]", "q_v_1 [rad]", "dq_2 [rad/s]",
                "tau_m_2 [N m]", "tau_1 [N m]", "cond_J_1 [1]"):
        assert col in cols
    # parameters of mixed units: no bracket
    assert cols[-4:] == ["theta_hat_1", "theta_hat_2", "theta_hat_3", "cond_J_1 [1]"]
    assert split_label("tau_1 [N m]") == ("tau_1", "N m")
    assert split_label("theta_hat_1") == ("theta_hat_1", None)


def test_pose_zyx_units_are_m_then_rad() -> None:
    sc = armsync.load_scenario("ur5-to-ur10")
    assert sc.leader.coordinates == "pose-zyx"  # type: ignore[attr-defined]
    units = {s: [signal_unit(s, k, sc) for k in range(1, 7)]
             for s in ("x_m", "e", "dx_v", "s", "z", "q", "dq_m_meas", "tau_cmd")}
    assert units["x_m"] == units["e"] == ["m"] * 3 + ["rad"] * 3
    assert units["dx_v"] == units["s"] == ["m/s"] * 3 + ["rad/s"] * 3
    assert units["z"] == ["m s"] * 3 + ["rad s"] * 3
    assert units["q"] == ["rad"] * 6 and units["dq_m_meas"] == ["rad/s"] * 6
    assert units["tau_cmd"] == ["N m"] * 6
    assert signal_unit("theta_hat", 1, sc) is None
    with pytest.raises(ValueError, match="component 7"):
        signal_unit("x", 7, sc)


def test_a_prismatic_joint_is_in_m_and_n(paper: Scenario, tmp_path: Path) -> None:
    head, tail = planar2_urdf(armsync.Planar2()).split('<joint name="j2" ')
    tail = tail.replace('type="revolute"', 'type="prismatic"', 1).replace(
        '<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>', 1)  # joint 2 slides along link 1
    text = head + '<joint name="j2" ' + tail
    assert text.count('type="prismatic"') == 1
    path = tmp_path / "rp.urdf"
    path.write_text(text)
    arm = PinocchioArm(str(path), "tip", coordinates="planar-xy")
    sc = dataclasses.replace(paper, leader=arm, follower=arm)
    assert [signal_unit("q", k, sc) for k in (1, 2)] == ["rad", "m"]
    assert [signal_unit("dq_m", k, sc) for k in (1, 2)] == ["rad/s", "m/s"]
    assert [signal_unit("tau", k, sc) for k in (1, 2)] == ["N m", "N"]
    assert [signal_unit("x", k, sc) for k in (1, 2)] == ["m", "m"]


def test_to_pandas_values_and_attrs(short: Result) -> None:
    df = short.to_pandas()
    assert df.index.name == "t" and np.array_equal(df.index.to_numpy(), short.t)
    assert df.shape == (501, 2 * len(SIGNALS))
    assert list(df.columns[:3]) == ["x_d_1", "x_d_2", "dx_d_1"]
    assert np.array_equal(df["tau_2"].to_numpy(), short["tau"][:, 1])
    assert np.array_equal(df[["q_v_1", "q_v_2"]].to_numpy(), short["q_v"])
    units = df.attrs["units"]
    assert units["t"] == "s" and units["x_m_1"] == "m" and units["dq_1"] == "rad/s"
    assert units["z_2"] == "m s" and units["tau_m_1"] == "N m"
    assert set(units) == {"t", *df.columns}
    assert df.attrs["scenario"] == "paper" and df.attrs["status"] == "ok"
    assert df.attrs["failure"] is None and df.attrs["wall_time_s"] == short.wall_time_s
    theta = with_signals(short, theta_hat=np.ones((short.t.size, 3))).to_pandas()
    assert "theta_hat_1" in theta.columns and "theta_hat_1" not in theta.attrs["units"]


def test_to_xarray_dims_and_attrs(short: Result, tmp_path: Path) -> None:
    r = with_signals(short, theta_hat=np.arange(3.0) * np.ones((short.t.size, 3)))
    ds = r.to_xarray()
    assert ds["x_m"].dims == ("t", "component")
    assert list(ds["component"].values) == [1, 2] and np.array_equal(ds["t"].values, short.t)
    assert np.array_equal(ds["x_m"].values, short["x_m"])
    assert ds["t"].attrs["units"] == "s" and ds["dx"].attrs["units"] == "m/s"
    assert ds["tau"].attrs["units"] == "N m" and ds["z"].attrs["units"] == "m s"
    assert ds["theta_hat"].dims == ("t", "theta_hat_component")
    assert ds["theta_hat"].sizes["theta_hat_component"] == 3
    assert "units" not in ds["theta_hat"].attrs
    assert ds.attrs == {"scenario": "paper", "status": "ok", "failure": "",
                        "wall_time_s": short.wall_time_s}
    assert float(ds["q"].sel(t=0.25, component=2)) == short["q"][250, 1]
    ds.to_netcdf(tmp_path / "run.nc", engine="scipy")  # the attrs are netCDF-ready


def test_pose_zyx_export_has_mixed_units() -> None:
    sc = armsync.load_scenario("ur5-to-ur10")
    r = zeros_result(sc, Failure("follower", 0.01, "non-finite state"))
    ds = r.to_xarray()
    assert ds["x_m"].attrs["units"] == "m, m, m, rad, rad, rad"
    assert ds["q"].attrs["units"] == "rad" and ds.sizes["component"] == 6
    assert ds.attrs["failure"] == "follower at t = 0.01 s: non-finite state"
    assert ds.attrs["status"] == "diverged" and ds.attrs["scenario"] == sc.name
    df = r.to_pandas()
    assert df.attrs["units"]["x_m_3"] == "m" and df.attrs["units"]["x_m_4"] == "rad"
    assert df.attrs["failure"] == {"arm": "follower", "t_s": 0.01, "reason": "non-finite state"}
    assert np.array_equal(df["x_m_4"].to_numpy(), r["x_m"][:, 3])


@pytest.mark.parametrize(("module", "method"), [("pandas", "to_pandas"),
                                                ("xarray", "to_xarray")])
def test_a_missing_extra_names_it(short: Result, monkeypatch: pytest.MonkeyPatch,
                                  module: str, method: str) -> None:
    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(InputError, match=rf"needs {module}.*pip install 'armsync\[data\]'"):
        getattr(short, method)()


def assert_same_run(loaded: Result, saved: Result, rtol: float) -> None:
    assert loaded.names == saved.names
    assert np.array_equal(loaded.t, saved.t) if rtol == 0 else np.allclose(loaded.t, saved.t)
    for name in saved.names:
        np.testing.assert_allclose(loaded[name], saved[name], rtol=rtol, atol=0, err_msg=name)
    assert loaded.status == saved.status and loaded.failure == saved.failure
    assert loaded.scenario.name == saved.scenario.name
    assert loaded.scenario.simulation == saved.scenario.simulation
    assert loaded.wall_time_s == saved.wall_time_s and loaded.versions == saved.versions


def test_load_result_round_trip_from_csv(short: Result, tmp_path: Path) -> None:
    save_result(short, tmp_path)
    loaded = armsync.load_result(tmp_path)
    assert_same_run(loaded, short, CSV_RTOL)
    assert loaded.versions["armsync"] == armsync.__version__


def test_load_result_from_parquet_only_is_exact(short: Result, tmp_path: Path) -> None:
    paths = save_result(short, tmp_path, timeseries="parquet")
    assert paths["timeseries_parquet"] == tmp_path / "timeseries.parquet"
    assert "timeseries" not in paths
    assert not (tmp_path / "timeseries.csv").exists()
    assert_same_run(armsync.load_result(tmp_path), short, 0.0)
    schema = pq.read_schema(tmp_path / "timeseries.parquet")
    unit = {f.name: (f.metadata or {}).get(b"unit") for f in schema}
    assert schema.names[:3] == ["t", "x_d_1", "x_d_2"]
    assert unit["t"] == b"s" and unit["dx_m_1"] == b"m/s" and unit["tau_2"] == b"N m"
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # atomic


def test_a_stopped_run_loads_with_its_failure(tmp_path: Path) -> None:
    sc = armsync.load_scenario("ur5-to-ur10")
    r = zeros_result(sc, Failure("leader", 0.01, "singular"))
    save_result(r, tmp_path, timeseries="both")
    loaded = armsync.load_result(tmp_path)
    assert loaded.failure == Failure("leader", 0.01, "singular") and loaded.status == "diverged"
    assert np.array_equal(loaded["x_m"], r["x_m"])  # from timeseries.parquet (exact)


def test_old_headers_without_units_still_read(short: Result, tmp_path: Path) -> None:
    save_result(short, tmp_path)
    csv = tmp_path / "timeseries.csv"
    header, body = csv.read_text().split("\n", 1)
    assert header.startswith("t [s],x_d_1 [m],")
    csv.write_text(",".join(split_label(c)[0] for c in header.split(",")) + "\n" + body)
    assert csv.read_text().startswith("t,x_d_1,x_d_2,dx_d_1,")
    t, signals = read_timeseries(csv)
    assert np.allclose(t, short.t) and set(signals) == set(SIGNALS)
    assert_same_run(armsync.load_result(tmp_path), short, CSV_RTOL)


@pytest.mark.parametrize(("name", "damage", "message"), [
    ("timeseries.parquet", b"PAR1 not really parquet", "timeseries.parquet: not a readable"),
    ("metrics.json", b"{cut", "metrics.json: not a readable JSON"),
    ("metrics.json", b'{"status": "fine"}', "metrics.json: status"),
    ("versions.json", b"[1, 2]", "versions.json"),
])
def test_a_corrupt_file_is_an_input_error_naming_it(short: Result, tmp_path: Path, name: str,
                                                    damage: bytes, message: str) -> None:
    save_result(short, tmp_path, timeseries="parquet")
    (tmp_path / name).write_bytes(damage)
    with pytest.raises(InputError, match=message):
        armsync.load_result(tmp_path)


def test_missing_files_are_input_errors_naming_them(short: Result, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a directory"):
        armsync.load_result(tmp_path / "nope")
    with pytest.raises(InputError, match=r"scenario\.toml: missing"):
        armsync.load_result(tmp_path)
    save_result(short, tmp_path)
    (tmp_path / "timeseries.csv").unlink()
    with pytest.raises(InputError, match=r"no timeseries\.csv or timeseries\.parquet"):
        armsync.load_result(tmp_path)
    save_result(short, tmp_path)
    (tmp_path / "metrics.json").unlink()
    with pytest.raises(InputError, match=r"metrics\.json: missing"):
        armsync.load_result(tmp_path)


def test_cli_timeseries_parquet_writes_it_and_report_animate_read_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scen = tmp_path / "short.toml"
    scen.write_text(f'base = "paper"\nname = "short"\n[simulation]\nt_end = {T_END}\n')
    out = tmp_path / "out"
    assert main(["run", str(scen), "--out", str(out), "--timeseries", "parquet"]) == 0
    assert "timeseries.parquet" in capsys.readouterr().out
    assert (out / "timeseries.parquet").is_file() and not (out / "timeseries.csv").exists()
    loaded = armsync.load_result(out)
    assert loaded.scenario.name == "short" and loaded.t[-1] == T_END
    assert json.loads((out / "metrics.json").read_text())["status"] == loaded.status == "ok"
    # 0.5 s at 10 frames per simulated second: 6 frames, read from the Parquet times
    assert frame_count(out, fps=10.0, speed=1.0) == 6
    assert main(["report", str(out), "--quiet"]) == 0
    (out / "timeseries.parquet").write_bytes(b"PAR1 cut short")
    assert main(["report", str(out), "--quiet"]) == 2
    assert "timeseries.parquet: not a readable Parquet file" in capsys.readouterr().err
    both = tmp_path / "both"
    assert main(["run", str(scen), "--out", str(both), "--quiet", "--timeseries", "both"]) == 0
    t_csv, s_csv = read_timeseries(both / "timeseries.csv")
    t_pq, s_pq = read_timeseries(both / "timeseries.parquet")
    assert np.allclose(t_csv, t_pq) and np.allclose(s_csv["tau"], s_pq["tau"], rtol=CSV_RTOL)
    with pytest.raises(SystemExit) as info:
        main(["run", str(scen), "--out", str(tmp_path / "x"), "--timeseries", "hdf5"])
    assert info.value.code == 2 and "invalid choice: 'hdf5'" in capsys.readouterr().err
