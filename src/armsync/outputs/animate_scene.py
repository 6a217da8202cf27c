"""The drawing of one animation frame: arm tracks, fixed axes, the artists that move.

Used by :mod:`armsync.outputs.animate`; see there for what is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from PIL import Image

from armsync.config.files import load_scenario
from armsync.config.scenario import Scenario
from armsync.errors import InputError
from armsync.models.base import ArmModel, Array, coordinate_groups
from armsync.outputs import palette
from armsync.outputs.animate_freeze import arm_axes, freeze_figure
from armsync.outputs.video import grab_rgb
from armsync.results.timeseries import read_timeseries, timeseries_file

#: Files of a run directory that the animation reads.
SCENARIO_FILE = "scenario.toml"
TIMESERIES_FILE = "timeseries.csv"
#: Files it writes.
GIF_FILE = "animation.gif"
MP4_FILE = "animation.mp4"

#: Signals the animation needs (``<name>_<k>`` columns of ``timeseries.csv``).
REQUIRED_SIGNALS = ("x_d", "x_m", "x", "q_m", "q_v", "q")


#: Figure size [in] and resolution [dpi]: 640 x 480 pixels (even, as H.264 needs).
FIGSIZE_IN = (6.4, 4.8)
DPI = 100
#: Opacity of the virtual manipulator's ghost.
GHOST_ALPHA = 0.35
#: Length of the tool-point trails in video time [s] (``speed`` times that simulated).
TRAIL_VIDEO_S = 1.0
#: Most points drawn for the whole desired path and for one trail.
PATH_MAX_POINTS = 2000
TRAIL_MAX_POINTS = 200
#: Samples of the run at which the arms' points set the axis limits (with the frames').
REACH_SAMPLES = 400
#: Margin around the arms and the path, as a fraction of the largest extent.
MARGIN = 0.06
#: Length of the tool-axis line of the 3-D view, as a fraction of the largest extent.
TOOL_AXIS_FRACTION = 0.08

LEADER_COLOR, VIRTUAL_COLOR, FOLLOWER_COLOR = palette.LEADER, palette.VIRTUAL, palette.FOLLOWER
PATH_COLOR = palette.PATH

Progress = Callable[[int, int], None]


def frame_times(t_start: float, t_end: float, *, fps: float, speed: float,
                max_frames: int | None = None) -> Array:
    """Simulated times of the frames: ``fps / speed`` frames per simulated second.

    Parameters
    ----------
    t_start, t_end : float
        First and last time of the run [s].
    fps : float
        Frames per second of video.
    speed : float
        Simulated seconds per second of video (2: twice real time).
    max_frames : int, optional
        Most frames; where the run would give more, this many evenly spaced over
        ``[t_start, t_end]`` instead.

    Returns
    -------
    ndarray, shape (F,)
        ``t_start + k speed / fps`` for ``k = 0, 1, ...`` up to ``t_end`` (so
        ``F = floor((t_end - t_start) fps / speed) + 1``), or the capped grid.
    """
    step = speed / fps
    count = int(math.floor((t_end - t_start) / step * (1.0 + 1e-12) + 1e-9)) + 1
    if max_frames is not None and count > max_frames:
        return np.linspace(t_start, t_end, max_frames)
    return t_start + step * np.arange(count)


def interp(t_frames: Array, t: Array, values: Array) -> Array:
    """Linear interpolation of each column of ``values`` (samples at ``t``)."""
    return np.column_stack([np.interp(t_frames, t, values[:, j]) for j in range(values.shape[1])])


def _position_dims(model: ArmModel) -> int:
    part = coordinate_groups(model)[0][1]
    return int(part.stop - part.start)


def _tool_axis(model: ArmModel, q: Array) -> Array:
    """Tool z axis in the base frame, for an arm with ``pose-zyx`` coordinates."""
    from armsync.models.pinocchio_arm import matrix_from_zyx

    R_ref = getattr(model, "reference_rotation", np.eye(3))
    R = R_ref @ matrix_from_zyx(model.fk(q)[3:6])  # R = R_ref Rz Ry Rx
    return np.asarray(R[:, 2], dtype=float)


@dataclass(frozen=True)
class ArmTrack:
    """One arm's polyline at every frame, and how to draw it."""

    label: str
    points: list[Array]
    tool_axes: list[Array] | None
    color: str
    alpha: float
    linestyle: str
    linewidth: float
    zorder: float


@dataclass(frozen=True)
class Tracks:
    """Everything the frames show, computed before drawing."""

    scenario: Scenario
    dim: int
    t: Array
    t_frames: Array
    arms: list[ArmTrack]
    path: Array
    desired: Array
    tips: dict[str, Array]
    reach: Array
    signals: dict[str, Array]


def trail_points(tracks: Tracks, name: str, i: int, trail_s: float,
                 most: int = TRAIL_MAX_POINTS) -> Array:
    """Tool-point trail ``name`` (``"x_m"`` or ``"x"``) at frame ``i``, shape ``(k, 3)``.

    The samples of the last ``trail_s`` seconds (at most about ``most`` of them), then the
    tool point of the arm's polyline at the frame time.
    """
    t_now = float(tracks.t_frames[i])
    lo = int(np.searchsorted(tracks.t, t_now - trail_s, side="left"))
    hi = int(np.searchsorted(tracks.t, t_now, side="right"))
    arm = tracks.arms[1 if name == "x_m" else 2]  # the leader's, the follower's tip
    return np.vstack([every(tracks.tips[name][lo:hi], most), arm.points[i][-1:]])


def check_run_directory(directory: Path) -> None:
    """Raise :class:`~armsync.errors.InputError` unless ``directory`` holds a run."""
    if not directory.is_dir():
        raise InputError(f"{directory}: not a directory (expected a run directory with "
                         f"{SCENARIO_FILE} and {TIMESERIES_FILE})")
    missing = [name for name, there in ((SCENARIO_FILE, (directory / SCENARIO_FILE).is_file()),
                                        (TIMESERIES_FILE, timeseries_file(directory) is not None))
               if not there]
    if missing:
        raise InputError(f"{directory}: not a run directory written by 'armsync run': "
                         f"missing {' and '.join(missing)}")


def load_tracks(directory: Path, times: Callable[[float, float], Array]) -> Tracks:
    """Read the run and compute the frames at ``times(t_first, t_last)``."""
    sc = load_scenario(directory / SCENARIO_FILE)
    ts = timeseries_file(directory) or directory / TIMESERIES_FILE
    t, signals = read_timeseries(ts)
    absent = [name for name in REQUIRED_SIGNALS if name not in signals]
    if absent:
        raise InputError(f"{ts}: no columns for {', '.join(absent)}")
    leader, follower = sc.leader, sc.follower
    for name, model in (("q_m", leader), ("q_v", leader), ("q", follower)):
        if signals[name].shape[1] != model.n:
            raise InputError(f"{ts}: {name} has "
                             f"{signals[name].shape[1]} components, the arm {model.n} joints")
    if np.any(np.diff(t) <= 0.0):
        raise InputError(f"{ts}: times are not increasing")
    dim = 3 if 3 in (_position_dims(leader), _position_dims(follower)) else 2
    t_frames = times(float(t[0]), float(t[-1]))

    def track(label: str, model: ArmModel, q: Array, color: str, alpha: float,
              linestyle: str, linewidth: float, zorder: float) -> ArmTrack:
        q_frames = interp(t_frames, t, q)
        points = [model.link_points(qi) for qi in q_frames]
        axes = ([_tool_axis(model, qi) for qi in q_frames]
                if getattr(model, "coordinates", None) == "pose-zyx" else None)
        return ArmTrack(label, points, axes, color, alpha, linestyle, linewidth, zorder)

    arms = [
        track("virtual (q_v)", leader, signals["q_v"], VIRTUAL_COLOR, GHOST_ALPHA, "--",
              4.0, 2.0),
        track("leader", leader, signals["q_m"], LEADER_COLOR, 1.0, "-", 2.5, 3.0),
        track("follower", follower, signals["q"], FOLLOWER_COLOR, 1.0, "-", 2.5, 4.0),
    ]
    n_pos = min(dim, signals["x_d"].shape[1])
    path = np.zeros((len(t), 3))
    path[:, :n_pos] = signals["x_d"][:, :n_pos]
    tips: dict[str, Array] = {}
    for name in ("x_m", "x"):
        tip = np.zeros((len(t), 3))
        tip[:, :n_pos] = signals[name][:, :n_pos]
        tips[name] = tip
    desired = interp(t_frames, t, path)
    # every arm's points at evenly spread samples of the whole run, for the axis limits
    rows = np.unique(np.linspace(0, len(t) - 1, min(len(t), REACH_SAMPLES)).astype(int))
    reach = np.vstack([model.link_points(signals[name][k])
                       for name, model in (("q_v", leader), ("q_m", leader), ("q", follower))
                       for k in rows])
    return Tracks(sc, dim, t, t_frames, arms, path, desired, tips, reach, signals)


def _limits(tracks: Tracks) -> tuple[Array, Array]:
    """Lower and upper corners of a box holding every arm, the path and the trails."""
    clouds = [tracks.path, *tracks.tips.values(), tracks.desired, tracks.reach]
    for arm in tracks.arms:
        clouds.extend(arm.points)
    return box(clouds, tracks.dim)


def box(clouds: list[Array], dim: int) -> tuple[Array, Array]:
    """Lower and upper corners of a box holding the points ``clouds``, with a margin."""
    pts = np.vstack(clouds)[:, :dim]
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        lo, hi = -np.ones(dim), np.ones(dim)
    span = max(float(np.max(hi - lo)), 1e-3)
    extra = MARGIN * span + 0.5 * np.maximum(0.0, 0.05 * span - (hi - lo))
    return lo - extra, hi + extra


def new_line(ax: Axes, dim: int, points: Array, **style: Any) -> Line2D:
    """A line of ``points`` in 2-D or 3-D axes."""
    if dim == 3:
        (line,) = ax.plot(points[:, 0], points[:, 1], points[:, 2], **style)
    else:
        (line,) = ax.plot(points[:, 0], points[:, 1], **style)
    return line


def set_points(line: Line2D, dim: int, points: Array) -> None:
    """Move ``line`` (from :func:`new_line`) to ``points``."""
    if dim == 3:
        line.set_data_3d(points[:, 0], points[:, 1], points[:, 2])  # type: ignore[attr-defined]
    else:
        line.set_data(points[:, 0], points[:, 1])


def every(points: Array, most: int) -> Array:
    """At most about ``most`` of ``points``, evenly strided, keeping the last."""
    stride = max(1, math.ceil(len(points) / most))
    return points if stride == 1 else np.vstack([points[::stride], points[-1:]])


class Canvas(FigureCanvasAgg):
    """An Agg canvas that draws only when a writer saves a frame.

    ``FuncAnimation`` asks for a ``draw_idle`` after updating each frame, which on a
    plain Agg canvas draws the whole figure once more before the writer's own
    ``savefig``: with no screen to show it on, that draw is wasted.
    """

    def draw_idle(self, *args: Any, **kwargs: Any) -> None:
        """Do nothing: every frame is drawn by the writer's ``savefig``."""


class Scene:
    """The figure with its artists, updated in place for each frame.

    The parts that do not move (axes, ticks, grid, labels, legend, title, the whole
    desired path) are drawn once by :meth:`freeze`, and then shown as an image behind
    the moving artists, which are all that each frame draws.
    """

    def __init__(self, tracks: Tracks, speed: float) -> None:
        self.tracks = tracks
        self.trail_s = TRAIL_VIDEO_S * speed
        dim = tracks.dim
        fig = Figure(figsize=FIGSIZE_IN, dpi=DPI)
        Canvas(fig)
        rect = (0.13, 0.1, 0.59, 0.82) if dim == 2 else (0.0, 0.03, 0.74, 0.9)
        lo, hi = _limits(tracks)
        ax = arm_axes(fig, rect, dim, lo, hi)
        self.ax = ax
        self.tool_len = TOOL_AXIS_FRACTION * float(np.max(hi - lo))
        path = new_line(ax, dim, every(tracks.path, PATH_MAX_POINTS), color=PATH_COLOR, lw=0.8,
                     zorder=1.0, label="desired path x_d")
        self.desired = new_line(ax, dim, tracks.desired[:1], color=PATH_COLOR, marker="x", ms=8,
                             mew=2.0, linestyle="none", zorder=5.0, label="x_d(t)")
        self.arm_lines: list[Line2D] = []
        self.axis_lines: list[Line2D | None] = []
        for arm in tracks.arms:
            self.arm_lines.append(new_line(
                ax, dim, arm.points[0], color=arm.color, alpha=arm.alpha,
                linestyle=arm.linestyle, lw=arm.linewidth, marker="o", ms=5.0,
                zorder=arm.zorder, label=arm.label))
            self.axis_lines.append(None if arm.tool_axes is None else new_line(
                ax, dim, self._axis_points(arm, 0), color=arm.color, alpha=arm.alpha,
                lw=1.5, zorder=arm.zorder))
        self.trails = {
            "x_m": new_line(ax, dim, tracks.tips["x_m"][:1], color=LEADER_COLOR, lw=1.0,
                         alpha=0.7, zorder=2.5, label="leader tip trail"),
            "x": new_line(ax, dim, tracks.tips["x"][:1], color=FOLLOWER_COLOR, lw=1.0,
                       alpha=0.7, zorder=2.5, label="follower tip trail"),
        }
        legend = fig.legend(handles=[self.arm_lines[1], self.arm_lines[0], self.arm_lines[2],
                                     path, self.desired, *self.trails.values()],
                            loc="upper left", bbox_to_anchor=(0.74, 0.87), fontsize=8,
                            frameon=False)
        mode = tracks.scenario.simulation.mode
        title = fig.text(0.75, 0.97, f"{tracks.scenario.name}\n({mode})",
                         fontsize=10, va="top")
        note = fig.text(0.76, 0.08, f"speed {speed:.3g}x real time", fontsize=8, color="0.3")
        self.stamp = fig.text(0.76, 0.14, "", fontsize=13, family="monospace")
        self.fig = fig
        self.static: list[Artist] = [path, legend, title, note]
        self.artists: list[Artist] = [self.desired, self.stamp, *self.arm_lines,
                                      *self.trails.values(),
                                      *[a for a in self.axis_lines if a is not None]]
        self.frozen = False

    def freeze(self) -> None:
        """Draw the parts that do not move once; show them as an image from then on."""
        if not self.frozen:
            freeze_figure(self.fig, self.artists, self.static, [self.ax])
            self.frozen = True

    def _axis_points(self, arm: ArmTrack, i: int) -> Array:
        assert arm.tool_axes is not None
        tip = arm.points[i][-1]
        return np.vstack([tip, tip + self.tool_len * arm.tool_axes[i]])

    def update(self, i: int) -> list[Artist]:
        """Move every artist to frame ``i``."""
        tr = self.tracks
        t_now = float(tr.t_frames[i])
        for arm, line, axis in zip(tr.arms, self.arm_lines, self.axis_lines, strict=True):
            set_points(line, tr.dim, arm.points[i])
            if axis is not None:
                set_points(axis, tr.dim, self._axis_points(arm, i))
        set_points(self.desired, tr.dim, tr.desired[i : i + 1])
        for name, line in self.trails.items():
            set_points(line, tr.dim, trail_points(tr, name, i, self.trail_s))
        self.stamp.set_text(f"t = {t_now:.2f} s")
        return self.artists


def scene_palette(scene: Scene, indices: list[int]) -> Image.Image:
    """A 256-colour palette for the frames ``indices`` of ``scene``, drawn one above another."""
    samples = []
    for i in indices:
        scene.update(i)
        samples.append(grab_rgb(scene.fig, DPI))
    w, h = samples[0].size
    sheet = Image.new("RGB", (w, h * len(samples)))
    for k, sample in enumerate(samples):
        sheet.paste(sample, (0, h * k))
    return sheet.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
