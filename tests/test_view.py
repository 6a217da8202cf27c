"""armsync.outputs.view: the rerun recording of a run, read back with rerun's own reader."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pyarrow as pa
import pytest
from matplotlib.colors import to_rgba
from rerun.chunk import RrdReader

import armsync.outputs.animate_scene as anim
from armsync.cli import main
from armsync.models import Planar2
from armsync.models.pinocchio_arm import PinocchioArm, robots_dir
from armsync.outputs.animate import frame_times
from armsync.outputs.run_dir import save_result
from armsync.outputs.view import RECORDING_FILE, TIMELINE, write_recording
from armsync.outputs.view_meshes import arm_meshes, mesh_archetype
from armsync.results.result import Result
from armsync.results.timeseries import read_timeseries
from tests.test_animate import shortened
from tests.test_pinocchio_arm import planar2_urdf

#: rerun stores positions as float32 (24-bit mantissa): for coordinates below 2 m the
#: round-off is below 2 * 2**-24 = 1.2e-7 m; the CSV's 12 digits add less than 1e-11.
FLOAT32_TOL = 2e-7
#: Scalars are float64; the CSV keeps 12 significant digits of values below ~1e3.
CSV_TOL = 1e-8
PAPER_T_END, PAPER_RATE = 2.0, 10.0     # 2001 samples, 21 poses
UR_T_END = 0.1
UR5_MESHES = 7  # base, shoulder, upper arm, forearm, wrist 1-3 (example-robot-data)

Entities = dict[str, dict[str, Any]]


def read_rrd(path: Path) -> Entities:
    """Every entity of the recording: its static components and its rows on ``sim_time``.

    ``{entity: {"static": {component: value}, "t_ns": array, component: [row values]}}``.
    """
    raw: dict[str, dict[str, Any]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        rb = chunk.to_record_batch()
        entry = raw.setdefault(chunk.entity_path, {"static": {}, "rows": []})
        comps = [n for n in rb.schema.names if ":" in n]
        if chunk.is_static:
            entry["static"].update({n: rb.column(n).to_pylist()[0] for n in comps})
            continue
        t = rb.column(TIMELINE).cast(pa.int64()).to_numpy()
        cols = {n: rb.column(n).to_pylist() for n in comps}
        entry["rows"] += [(int(t[k]), {n: v[k] for n, v in cols.items()}) for k in range(len(t))]
    out: Entities = {}
    for entity, entry in raw.items():
        rows = sorted(entry["rows"], key=lambda r: r[0])
        names = {n for _, r in rows for n in r}
        out[entity] = {"static": entry["static"], "t_ns": np.array([t for t, _ in rows]),
                       **{n: [r.get(n) for _, r in rows] for n in names}}
    return out


def packed(color: str, alpha: float = 1.0) -> int:
    """rerun's 0xRRGGBBAA of a matplotlib colour, computed here independently."""
    r, g, b, a = (int(round(255 * c)) for c in to_rgba(color, alpha))
    return (r << 24) | (g << 16) | (b << 8) | a


@pytest.fixture(scope="module")
def paper_view(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Result, Entities]:
    directory = tmp_path_factory.mktemp("paper-view")
    result = shortened("paper", PAPER_T_END)
    assert result.status == "ok"
    save_result(result, directory)
    rec = write_recording(directory, rate_hz=PAPER_RATE)
    assert rec.path == directory / RECORDING_FILE
    return directory, result, read_rrd(rec.path)


@pytest.fixture(scope="module")
def ur_view(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Result, Entities]:
    directory = tmp_path_factory.mktemp("ur-view")
    result = shortened("ur5-to-ur10", UR_T_END, mode="sampled")
    assert result.status == "ok"
    save_result(result, directory)
    rec = write_recording(directory)  # 50 Hz: 6 poses
    return directory, result, read_rrd(rec.path)


def test_recording_timeline_and_entities(paper_view: tuple[Path, Result, Entities]) -> None:
    directory, result, ent = paper_view
    for arm in ("leader", "virtual", "follower"):
        for part in ("skeleton", "joints"):
            assert f"/world/{arm}/{part}" in ent
    assert "/world/leader/trail" in ent and "/world/follower/trail" in ent
    t_frames = frame_times(0.0, PAPER_T_END, fps=PAPER_RATE, speed=1.0)
    assert len(t_frames) == 21
    for entity in ("/world/follower/skeleton", "/world/virtual/joints", "/world/desired"):
        np.testing.assert_array_equal(ent[entity]["t_ns"], np.round(t_frames * 1e9))
    for entity in ("/plots/position_error/sync", "/plots/torque/leader"):
        assert len(ent[entity]["t_ns"]) == len(result.t) == 2001
        np.testing.assert_array_equal(ent[entity]["t_ns"], np.round(result.t * 1e9))
    assert not list(directory.glob(".recording*"))  # the temporary file was renamed


def test_follower_tool_point_is_the_csv_value(paper_view: tuple[Path, Result, Entities]
                                              ) -> None:
    directory, _, ent = paper_view
    t, sig = read_timeseries(directory / "timeseries.csv")
    sk = ent["/world/follower/skeleton"]
    for k in (0, 7, 20):  # frame times 0, 0.7, 2.0 s fall on samples (1 kHz)
        row = int(np.argmin(np.abs(t - sk["t_ns"][k] * 1e-9)))
        assert abs(t[row] - sk["t_ns"][k] * 1e-9) < 1e-9
        strip = np.array(sk["LineStrips3D:strips"][k][0])
        assert strip.shape == (3, 3)  # base, elbow, tip of the two-link arm
        np.testing.assert_allclose(strip[-1, :2], sig["x"][row], rtol=0, atol=FLOAT32_TOL)
        assert strip[-1, 2] == 0.0
        lead = np.array(ent["/world/leader/skeleton"]["LineStrips3D:strips"][k][0])
        np.testing.assert_allclose(lead[-1, :2], sig["x_m"][row], rtol=0, atol=FLOAT32_TOL)
        joints = np.array(ent["/world/virtual/joints"]["Points3D:positions"][k])
        np.testing.assert_allclose(joints[-1, :2], sig["x_v"][row], rtol=0, atol=FLOAT32_TOL)


def test_plots_are_the_runs_errors_and_torques(paper_view: tuple[Path, Result, Entities]
                                               ) -> None:
    _, result, ent = paper_view
    sync = np.array(ent["/plots/position_error/sync"]["Scalars:scalars"])[:, 0]
    np.testing.assert_allclose(sync, np.linalg.norm(result["x"] - result["x_m"], axis=1),
                               rtol=0, atol=CSV_TOL)
    est = np.array(ent["/plots/position_error/estimate"]["Scalars:scalars"])[:, 0]
    np.testing.assert_allclose(est, np.linalg.norm(result["x_v"] - result["x_m"], axis=1),
                               rtol=0, atol=CSV_TOL)
    assert sync[0] > 0.05  # the follower starts away from the leader: not a zero series
    tau = np.array(ent["/plots/torque/follower"]["Scalars:scalars"])
    assert tau.shape == (2001, 2)
    np.testing.assert_allclose(tau, result["tau"], rtol=1e-10, atol=CSV_TOL)
    assert ent["/plots/torque/leader"]["static"]["SeriesLines:names"] == ["tau_m_1", "tau_m_2"]
    assert "/plots/orientation_error/sync" not in ent  # two-link: position only


def test_colours_are_the_animations(paper_view: tuple[Path, Result, Entities]) -> None:
    _, _, ent = paper_view
    expected = {"leader": packed(anim.LEADER_COLOR), "follower": packed(anim.FOLLOWER_COLOR),
                "virtual": packed(anim.VIRTUAL_COLOR, anim.GHOST_ALPHA)}
    assert len(set(expected.values())) == 3
    for arm, color in expected.items():
        for part in ("skeleton", "joints"):
            style = ent[f"/world/{arm}/{part}"]["static"]
            key = "LineStrips3D:colors" if part == "skeleton" else "Points3D:colors"
            assert style[key] == [color], (arm, part)
    assert ent["/world/desired_path"]["static"]["LineStrips3D:colors"] == [
        packed(anim.PATH_COLOR)]
    assert ent["/plots/position_error/sync"]["static"]["SeriesLines:colors"] == [
        packed(anim.FOLLOWER_COLOR)]


def test_recording_is_valid_for_rerun(paper_view: tuple[Path, Result, Entities]) -> None:
    """The SDK's own command-line tool loads and checks the file; it carries a layout."""
    directory, _, _ = paper_view
    path = directory / RECORDING_FILE
    done = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "verified without error" in done.stdout + done.stderr
    assert len(RrdReader(path).blueprints()) == 1


def test_urdf_arms_have_meshes_placed_on_the_skeleton(
        ur_view: tuple[Path, Result, Entities]) -> None:
    _, result, ent = ur_view
    sc = result.scenario
    for arm, model, color in (("leader", sc.leader, packed(anim.LEADER_COLOR)),
                              ("virtual", sc.leader, packed(anim.VIRTUAL_COLOR, anim.GHOST_ALPHA)),
                              ("follower", sc.follower, packed(anim.FOLLOWER_COLOR))):
        links = sorted(e for e in ent if e.startswith(f"/world/{arm}/links/")
                       and e.endswith("/mesh"))
        assert len(links) == UR5_MESHES, links
        for entity in links:
            mesh = ent[entity]["static"]
            vertices = np.array(mesh["Mesh3D:vertex_positions"])
            triangles = np.array(mesh["Mesh3D:triangle_indices"])
            assert len(vertices) > 100 and len(triangles) > 100
            assert triangles.min() == 0 and triangles.max() < len(vertices)
            assert mesh["Mesh3D:albedo_factor"] == [color]
        # each mesh sits at a joint origin of the skeleton (the UR visuals have no offset)
        strips = ent[f"/world/{arm}/skeleton"]["LineStrips3D:strips"]
        for entity in links:
            placed = ent[entity.removesuffix("/mesh")]
            assert len(placed["t_ns"]) == len(strips) == 6
            for k, strip in enumerate(strips):
                p = np.array(placed["Transform3D:translation"][k][0])
                gap = np.min(np.linalg.norm(np.array(strip[0]) - p, axis=1))
                assert gap < 1e-6, (entity, k, gap)
        # the rotations: the tool point is rigidly attached to the last link (wrist 3)
        m = model.model
        d = m.createData()
        pin.forwardKinematics(m, d, pin.neutral(m))
        pin.updateFramePlacements(m, d)
        offset = d.oMi[m.njoints - 1].actInv(d.oMf[m.getFrameId("tool0")]).translation
        wrist = ent[f"/world/{arm}/links/wrist_3_link_0"]
        for k, strip in enumerate(strips):
            R = np.array(wrist["Transform3D:mat3x3"][k]).reshape(3, 3).T  # column-major
            p = np.array(wrist["Transform3D:translation"][k][0])
            np.testing.assert_allclose(p + R @ offset, np.array(strip[0])[-1], atol=1e-6)
    assert "/plots/orientation_error/sync" in ent  # pose coordinates: both groups


def test_stl_mesh_is_logged_as_the_file(tmp_path: Path) -> None:
    """A mesh that rerun reads itself goes in as Asset3D with its bytes and URDF scale."""
    stl = robots_dir() / "ur_description/meshes/ur5/collision/forearm.stl"
    visual = (f'<visual><geometry><mesh filename="{stl}" scale="2 2 2"/></geometry></visual>')
    cylinder = '<visual><geometry><cylinder radius="0.02" length="0.3"/></geometry></visual>'
    text = planar2_urdf(Planar2()).replace('<link name="link2">', f'<link name="link2">{visual}')
    text = text.replace('<link name="link1">', f'<link name="link1">{cylinder}')
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    arm = PinocchioArm(str(path), "tip", coordinates="planar-xy")
    meshes, note = arm_meshes(arm)
    assert meshes is not None and len(meshes.meshes) == 1
    assert "1 meshes (1 primitive shapes left to the skeleton)" in note
    import rerun as rr

    rec = rr.RecordingStream("armsync-test")
    out = tmp_path / "mesh.rrd"
    rec.save(out)
    rec.log("arm/mesh", *mesh_archetype(rr, meshes.meshes[0], (1, 2, 3, 4)), static=True,
            strict=True)
    rec.flush()
    rec.disconnect()
    got = read_rrd(out)["/arm/mesh"]["static"]
    assert bytes(got["Asset3D:blob"][0]) == stl.read_bytes()
    assert got["Asset3D:media_type"] == ["model/stl"]
    assert got["Transform3D:scale"] == [[2.0, 2.0, 2.0]]


# -- command line ---------------------------------------------------------------------
def test_cli_view_writes_the_file(paper_view: tuple[Path, Result, Entities],
                                  capsys: pytest.CaptureFixture[str]) -> None:
    directory, _, _ = paper_view
    path = directory / RECORDING_FILE
    path.unlink()
    assert main(["view", str(directory), "--rate", "5"]) == 0
    out = capsys.readouterr().out
    assert path.is_file()
    assert f"wrote {path}" in out and f"rerun {path}" in out
    assert "11 poses at 5 Hz" in out
    assert len(read_rrd(path)["/world/leader/skeleton"]["t_ns"]) == 11
    assert main(["view", str(directory), "--quiet"]) == 0
    assert capsys.readouterr().out == ""


def test_cli_view_without_rerun_names_the_extra(paper_view: tuple[Path, Result, Entities],
                                                monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    directory, _, _ = paper_view
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun raises ImportError
    assert main(["view", str(directory)]) == 2
    assert "pip install 'armsync[view]'" in capsys.readouterr().err


#: Directories that are not (whole) run directories: file name -> "copy" (of the paper
#: run's) or the text to write; and what the error says.
BAD_DIRECTORIES = [
    ({}, "not a run directory written by 'armsync run': missing scenario.toml and "
         "timeseries.csv"),
    ({"scenario.toml": "copy"}, "missing timeseries.csv"),
    ({"scenario.toml": "copy", "timeseries.csv": "t\n"}, "timeseries.csv: no samples"),
    ({"scenario.toml": "copy", "timeseries.csv": "t,x_1\n0,1\n"},
     "timeseries.csv: no columns for x_d, x_m, q_m, q_v, q"),
]


@pytest.mark.parametrize(("files", "message"), BAD_DIRECTORIES)
def test_cli_view_bad_directory_is_an_input_error(
        tmp_path: Path, files: dict[str, str], message: str,
        paper_view: tuple[Path, Result, Entities], capsys: pytest.CaptureFixture[str]) -> None:
    source, _, _ = paper_view
    for name, text in files.items():
        (tmp_path / name).write_text((source / name).read_text() if text == "copy" else text)
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"armsync: error: {tmp_path}") and message in err, err
    assert "Traceback" not in err
    assert main(["animate", str(tmp_path), "--quiet"]) == 2  # animate refuses it too
    assert not (tmp_path / RECORDING_FILE).exists()


def test_cli_view_rejects_a_bad_rate(paper_view: tuple[Path, Result, Entities]) -> None:
    directory, _, _ = paper_view
    with pytest.raises(SystemExit) as exc:
        main(["view", str(directory), "--rate", "0"])
    assert exc.value.code == 2


def test_poses_are_capped(paper_view: tuple[Path, Result, Entities],
                          monkeypatch: pytest.MonkeyPatch) -> None:
    """A rate that would give more than MAX_POSES poses spreads that many over the run."""
    import armsync.outputs.view as view

    directory, _, _ = paper_view
    monkeypatch.setattr(view, "MAX_POSES", 5)
    rec = view.write_recording(directory, rate_hz=1000.0)
    assert rec.frames == 5 and rec.rate_hz == pytest.approx(4 / PAPER_T_END)
    ent = read_rrd(rec.path)
    np.testing.assert_array_equal(ent["/world/leader/skeleton"]["t_ns"],
                                  np.round(np.linspace(0.0, PAPER_T_END, 5) * 1e9))
    assert len(ent["/plots/torque/follower"]["t_ns"]) == 2001  # the plots keep every sample


def test_missing_mesh_leaves_the_skeleton(tmp_path: Path) -> None:
    """A mesh file that is not there: no meshes, and a note saying which file."""
    missing = tmp_path / "gone.stl"
    visual = f'<visual><geometry><mesh filename="{missing}"/></geometry></visual>'
    path = tmp_path / "arm.urdf"
    path.write_text(planar2_urdf(Planar2()).replace('<link name="link2">',
                                                    f'<link name="link2">{visual}'))
    meshes, note = arm_meshes(PinocchioArm(str(path), "tip", coordinates="planar-xy"))
    assert meshes is None
    assert note.startswith(f"{path}: no meshes (Could not load resource {missing}")
