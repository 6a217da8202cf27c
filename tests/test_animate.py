"""armsync.outputs.animate: arm polylines, frames of a finished run, GIF/MP4 output, errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

import armsync.outputs.animate_scene as anim
from armsync.config.files import load_scenario
from armsync.engines.simulator import simulate
from armsync.models import Planar2
from armsync.models.pinocchio_arm import PinocchioArm
from armsync.outputs.animate import animate, frame_count, frame_times
from armsync.outputs.run_dir import save_result
from armsync.results.result import Result
from armsync.results.timeseries import read_timeseries
from tests.test_pinocchio_arm import planar2_urdf

#: link_points and fk evaluate the same kinematics: round-off only.
KIN_TOL = 1e-9
#: The CSV keeps 12 significant digits; the drawn tool points interpolate joint angles
#: at the frame times, which here fall on samples (1 kHz, frame steps of 0.1 s or 0.05 s).
CSV_TOL = 1e-8
#: A tip moving ~0.4 m over the run shifts its arm's pixels by tens of pixels.
MIN_SHIFT_PX = 5.0
#: RGB distance under which a pixel counts as an arm's colour (GIF palette, antialiasing).
COLOR_TOL = 40.0

PAPER_T_END = 2.0
PAPER_FPS, PAPER_SPEED = 10.0, 1.0     # 21 frames
UR_T_END = 0.3
UR_FPS, UR_SPEED = 20.0, 1.0           # 7 frames


def shortened(name: str, t_end: float, **changes: object) -> Result:
    sc = load_scenario(name)
    sim = dataclasses.replace(sc.simulation, t_end=t_end, **changes)
    return simulate(dataclasses.replace(sc, simulation=sim))


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Result]:
    directory = tmp_path_factory.mktemp("paper")
    result = shortened("paper", PAPER_T_END)
    assert result.status == "ok"
    save_result(result, directory)
    return directory, result


@pytest.fixture(scope="module")
def ur_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Result]:
    directory = tmp_path_factory.mktemp("ur5-to-ur10")
    result = shortened("ur5-to-ur10", UR_T_END, mode="sampled")
    assert result.status == "ok"
    save_result(result, directory)
    return directory, result


def gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB"), dtype=float))
    return frames


def color_centroid(frame: np.ndarray, color: str, width: int) -> np.ndarray:
    """Mean pixel position of ``color`` left of column ``width`` (the axes, not the legend)."""
    dist = np.linalg.norm(frame[:, :width] - 255.0 * np.array(to_rgb(color)), axis=2)
    rows, cols = np.nonzero(dist < COLOR_TOL)
    assert len(rows) > 50, f"no {color} arm in the frame"
    return np.array([rows.mean(), cols.mean()])


# -- link_points ---------------------------------------------------------------------

def test_planar2_link_points_are_base_elbow_tip() -> None:
    arm = Planar2(a1=1.2, a2=0.8)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (10, 2)):
        pts = arm.link_points(q)
        assert pts.shape == (3, 3)
        assert np.array_equal(pts[0], np.zeros(3))
        assert np.allclose(pts[-1, :2], arm.fk(q), rtol=0, atol=KIN_TOL)
        assert np.allclose(pts[:, 2], 0.0)
        assert np.linalg.norm(pts[1] - pts[0]) == pytest.approx(arm.a1, abs=KIN_TOL)
        assert np.linalg.norm(pts[2] - pts[1]) == pytest.approx(arm.a2, abs=KIN_TOL)
        assert np.arctan2(pts[1, 1], pts[1, 0]) == pytest.approx(np.angle(np.exp(1j * q[0])))


def test_pinocchio_link_points_match_planar2_built_from_the_same_urdf(tmp_path: Path) -> None:
    p = Planar2(a1=1.1, a2=0.9)
    urdf = tmp_path / "planar2.urdf"
    urdf.write_text(planar2_urdf(p))
    arm = PinocchioArm(str(urdf), "tip", coordinates="planar-xy")
    for q in np.random.default_rng(4).uniform(-3.0, 3.0, (10, 2)):
        # the first joint sits on the base: given once, so both are base, elbow, tip
        assert np.allclose(arm.link_points(q), p.link_points(q), rtol=0, atol=KIN_TOL)


def test_ur5_link_points_end_at_the_tool_and_keep_link_lengths() -> None:
    arm = PinocchioArm("ur5", "tool0")
    rng = np.random.default_rng(5)
    qs = rng.uniform(-np.pi, np.pi, (8, 6))
    lengths = None
    for q in qs:
        pts = arm.link_points(q)
        assert pts.shape[1] == 3
        assert np.array_equal(pts[0], np.zeros(3))
        assert np.allclose(pts[-1], arm.fk(q)[:3], rtol=0, atol=KIN_TOL)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        assert np.all(seg > 1e-6)  # no repeated points
        if lengths is None:
            lengths = seg
        assert np.allclose(seg, lengths, rtol=0, atol=KIN_TOL)  # rigid links, any q
    # a pure function of q: other calls in between change nothing
    first = arm.link_points(qs[0])
    arm.fk(qs[1])
    arm.mass_matrix(qs[2])
    assert np.array_equal(arm.link_points(qs[0]), first)


# -- frames --------------------------------------------------------------------------

def test_effective_speed_is_the_playback_speed_of_capped_frames() -> None:
    from armsync.outputs.animate import effective_speed

    full = frame_times(0.0, 30.0, fps=25.0, speed=2.0)
    assert effective_speed(full, 25.0, 2.0) == pytest.approx(2.0)
    capped = frame_times(0.0, 30.0, fps=25.0, speed=2.0, max_frames=31)  # 30 s in 1.2 s
    assert effective_speed(capped, 25.0, 2.0) == pytest.approx(25.0)


def test_frame_times_resample_at_fps_over_speed_and_cap_evenly() -> None:
    t = frame_times(0.0, 30.0, fps=25.0, speed=2.0)
    assert len(t) == 376 and t[0] == 0.0 and t[-1] == pytest.approx(30.0)
    assert np.allclose(np.diff(t), 0.08)
    assert len(frame_times(0.0, 0.3, fps=20.0, speed=1.0)) == 7
    assert len(frame_times(0.0, 1.0, fps=25.0, speed=0.5)) == 51  # slow motion
    capped = frame_times(0.0, 30.0, fps=25.0, speed=2.0, max_frames=10)
    assert np.allclose(capped, np.linspace(0.0, 30.0, 10))
    assert len(frame_times(0.0, 2.0, fps=10.0, speed=1.0, max_frames=100)) == 21


def test_read_timeseries_gives_the_signals_back(paper_run: tuple[Path, Result]) -> None:
    directory, result = paper_run
    t, signals = read_timeseries(directory / "timeseries.csv")
    assert np.allclose(t, result.t, rtol=0, atol=1e-12)
    for name in ("x_d", "x_m", "x_v", "x", "q_m", "q_v", "q"):
        assert np.allclose(signals[name], result[name], rtol=1e-10, atol=1e-12), name


def test_drawn_tool_points_are_the_logged_tips(paper_run: tuple[Path, Result],
                                               ur_run: tuple[Path, Result]) -> None:
    for (directory, result), fps in ((paper_run, PAPER_FPS), (ur_run, UR_FPS)):
        tracks = anim.load_tracks(directory, lambda t0, t1, fps=fps: frame_times(
            t0, t1, fps=fps, speed=1.0))
        rows = np.searchsorted(result.t, tracks.t_frames - 1e-9)
        assert np.allclose(result.t[rows], tracks.t_frames, atol=1e-9)
        n_pos = tracks.dim
        virtual, leader, follower = tracks.arms
        for track, name in ((leader, "x_m"), (virtual, "x_v"), (follower, "x")):
            tips = np.array([pts[-1, :n_pos] for pts in track.points])
            assert np.allclose(tips, result[name][rows, :n_pos], rtol=0, atol=CSV_TOL), name


# -- animate -------------------------------------------------------------------------

def test_paper_animation_gif_and_mp4(paper_run: tuple[Path, Result]) -> None:
    directory, _ = paper_run
    expected = int(PAPER_T_END * PAPER_FPS / PAPER_SPEED) + 1
    assert frame_count(directory, fps=PAPER_FPS, speed=PAPER_SPEED) == expected
    calls: list[tuple[int, int]] = []
    paths = animate(directory, fps=PAPER_FPS, speed=PAPER_SPEED,
                    progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, expected) for k in range(1, expected + 1)]
    assert paths["gif"] == directory / "animation.gif"
    frames = gif_frames(paths["gif"])
    assert len(frames) == expected
    assert frames[0].shape == (480, 640, 3)
    with Image.open(paths["gif"]) as im:
        assert im.info["duration"] == pytest.approx(1000.0 / PAPER_FPS)
    axes_width = int(0.72 * 640)  # the legend and the time stamp are right of it
    for color in (anim.LEADER_COLOR, anim.FOLLOWER_COLOR):
        shift = np.linalg.norm(color_centroid(frames[-1], color, axes_width)
                               - color_centroid(frames[0], color, axes_width))
        assert shift > MIN_SHIFT_PX, color
    # mp4: imageio-ffmpeg is in the dev extra
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    mp4 = paths["mp4"]
    assert mp4 == directory / "animation.mp4"
    head = mp4.read_bytes()[:12]
    assert head[4:8] == b"ftyp"
    n_mp4, _secs = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert n_mp4 == expected
    # written atomically: no temporary file is left
    assert not [p.name for p in directory.iterdir() if p.name.startswith(".")]


def test_max_frames_caps_the_gif_and_mp4_can_be_skipped(
        paper_run: tuple[Path, Result], tmp_path: Path) -> None:
    src, _ = paper_run
    for name in ("scenario.toml", "timeseries.csv"):
        (tmp_path / name).write_bytes((src / name).read_bytes())
    paths = animate(tmp_path, fps=25.0, speed=1.0, max_frames=4, mp4=False)
    assert set(paths) == {"gif"} and not (tmp_path / "animation.mp4").exists()
    assert len(gif_frames(paths["gif"])) == 4
    assert frame_count(tmp_path, fps=25.0, speed=1.0, max_frames=4) == 4


def test_ur5_to_ur10_animation_is_3d(ur_run: tuple[Path, Result]) -> None:
    directory, _ = ur_run
    tracks = anim.load_tracks(directory, lambda t0, t1: frame_times(t0, t1, fps=UR_FPS,
                                                                     speed=UR_SPEED))
    assert tracks.dim == 3
    assert all(arm.tool_axes is not None for arm in tracks.arms)
    for arm in tracks.arms:  # the tool z axis of the tool-down reference points down
        assert arm.tool_axes is not None
        assert all(axis[2] < -0.5 for axis in arm.tool_axes)
    expected = int(round(UR_T_END * UR_FPS / UR_SPEED)) + 1
    paths = animate(directory, fps=UR_FPS, speed=UR_SPEED, mp4=False)
    assert len(gif_frames(paths["gif"])) == expected == frame_count(
        directory, fps=UR_FPS, speed=UR_SPEED)


def test_not_a_run_directory_raises_value_error_naming_the_file(
        tmp_path: Path, paper_run: tuple[Path, Result]) -> None:
    with pytest.raises(ValueError, match=r"scenario\.toml.*timeseries\.csv"):
        animate(tmp_path)
    with pytest.raises(ValueError, match=r"timeseries\.csv"):
        frame_count(tmp_path)
    (tmp_path / "scenario.toml").write_bytes((paper_run[0] / "scenario.toml").read_bytes())
    with pytest.raises(ValueError, match=r"missing timeseries\.csv$"):
        animate(tmp_path)
    (tmp_path / "timeseries.csv").write_text("t,x_1\n")
    with pytest.raises(ValueError, match="no samples"):
        animate(tmp_path)
    with pytest.raises(ValueError, match="not a directory"):
        animate(tmp_path / "scenario.toml")
    with pytest.raises(ValueError, match="speed"):
        animate(paper_run[0], speed=0.0)
    assert not (tmp_path / "animation.gif").exists()
