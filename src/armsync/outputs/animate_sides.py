"""Leader and follower side by side, each in its own axes at its own scale.

:mod:`armsync.outputs.animate` draws the three arms in one base frame. That view stops saying much
when the follower works in another space than the leader: a ``[mapping]`` that scales or
moves the leader's workspace onto the follower's, arms of different joint counts, or arms
so different in size that one is a speck beside the other. Then (:func:`side_by_side`) the
frame has two axes:

- left, the leader (joints ``q_m``) with its virtual-manipulator ghost (``q_v``) and the
  leader's tip trail, and the desired path ``x_d`` of a simulated leader (a recorded
  leader tracks none);
- right, the follower (``q``) with its tip trail, and the mapped leader
  ``A x_m + o`` (the point it synchronizes with) and mapped virtual manipulator
  ``A x_v + o`` (its reference, :func:`armsync.models.mapping.map_reference`).

3-D axes for arms with 3-D positions, 2-D axes for planar ones; both with the limits of
their own side. Every other run keeps the one-frame view of :mod:`armsync.outputs.animate_scene`
unchanged, pixel for pixel.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from armsync.config.mapping import reach
from armsync.config.scenario import Scenario
from armsync.models.base import Array, coordinate_groups
from armsync.outputs.animate_freeze import arm_axes, freeze_figure
from armsync.outputs.animate_scene import (
    DPI,
    LEADER_COLOR,
    PATH_COLOR,
    PATH_MAX_POINTS,
    REACH_SAMPLES,
    TOOL_AXIS_FRACTION,
    TRAIL_VIDEO_S,
    VIRTUAL_COLOR,
    ArmTrack,
    Canvas,
    Scene,
    Tracks,
    box,
    every,
    interp,
    new_line,
    set_points,
    trail_points,
)

#: Reach ratio (larger / smaller) from which two arms are drawn side by side even with
#: the identity map: the smaller one would be a few pixels in a common frame. The built-in
#: pairs stay below it (paper 1.2, ur5-to-ur10 1.41, z1-to-ur5 1.57).
SIDE_BY_SIDE_REACH_RATIO = 2.0
#: Figure size [in] of the side-by-side view: 960 x 480 pixels at :data:`DPI`.
FIGSIZE_SIDES_IN = (9.6, 4.8)
#: Axes rectangles (left, bottom, width, height) in figure fractions, left and right.
RECTS_3D = ((0.0, 0.13, 0.5, 0.78), (0.5, 0.13, 0.5, 0.78))
RECTS_2D = ((0.08, 0.23, 0.4, 0.65), (0.57, 0.23, 0.4, 0.65))


def side_by_side(sc: Scenario) -> bool:
    """Whether a run of ``sc`` is drawn side by side (module docstring).

    True for a map that is not the identity, different joint counts or operational
    coordinates, or reaches whose ratio is :data:`SIDE_BY_SIDE_REACH_RATIO` or more.
    """
    leader, follower = sc.leader, sc.follower
    if not sc.workspace_map.identity or leader.n != follower.n:
        return True
    if [s for _, s, _ in coordinate_groups(leader)] != \
            [s for _, s, _ in coordinate_groups(follower)]:
        return True
    r_m, r = reach(leader), reach(follower)
    return max(r_m, r) >= SIDE_BY_SIDE_REACH_RATIO * min(r_m, r)


def scene_for(tracks: Tracks, speed: float) -> Scene:
    """The scene of a run: :class:`SideScene` where :func:`side_by_side`, else one frame."""
    return SideScene(tracks, speed) if side_by_side(tracks.scenario) else Scene(tracks, speed)


def mapped(sc: Scenario, x: Array) -> Array:
    """Positions of ``A x + o`` (rows of operational coordinates ``x``), shape ``(N, 3)``."""
    y = sc.workspace_map.apply_rows(x)
    pos = coordinate_groups(sc.follower)[0][1]
    out = np.zeros((len(y), 3))
    k = min(pos.stop - pos.start, 3)
    out[:, :k] = y[:, pos][:, :k]
    return out


def _reach_points(tracks: Tracks, names: tuple[str, ...], model: Any) -> list[Array]:
    """The arm's link points at evenly spread samples of the run (for the axis limits)."""
    t = tracks.t
    rows = np.unique(np.linspace(0, len(t) - 1, min(len(t), REACH_SAMPLES)).astype(int))
    return [model.link_points(tracks.signals[name][k]) for name in names for k in rows]


class SideScene(Scene):
    """The side-by-side figure, updated in place for each frame (as :class:`Scene`)."""

    def __init__(self, tracks: Tracks, speed: float) -> None:  # noqa: D107
        self.tracks = tracks
        self.trail_s = TRAIL_VIDEO_S * speed
        sc, dim = tracks.scenario, tracks.dim
        fig = Figure(figsize=FIGSIZE_SIDES_IN, dpi=DPI)
        Canvas(fig)
        virtual, leader, follower = tracks.arms
        self.show_path = sc.recording is None
        self.target = interp(tracks.t_frames, tracks.t, mapped(sc, tracks.signals["x_m"]))
        self.reference = interp(tracks.t_frames, tracks.t, mapped(sc, tracks.signals["x_v"]))
        target_all = mapped(sc, tracks.signals["x_m"])
        lead_cloud = [*virtual.points, *leader.points, tracks.tips["x_m"],
                      *_reach_points(tracks, ("q_m", "q_v"), sc.leader)]
        if self.show_path:
            lead_cloud += [tracks.path, tracks.desired]
        foll_cloud = [*follower.points, tracks.tips["x"], target_all,
                      *_reach_points(tracks, ("q",), sc.follower)]
        rects = RECTS_3D if dim == 3 else RECTS_2D
        self.axes: list[Any] = []
        self.tool_lens: list[float] = []
        for rect, cloud in zip(rects, (lead_cloud, foll_cloud), strict=True):
            lo, hi = box(cloud, dim)
            ax = arm_axes(fig, rect, dim, lo, hi)
            self.axes.append(ax)
            self.tool_lens.append(TOOL_AXIS_FRACTION * float(np.max(hi - lo)))
        left, right = self.axes
        static: list[Artist] = []
        if self.show_path:
            static.append(new_line(left, dim, every(tracks.path, PATH_MAX_POINTS),
                                color=PATH_COLOR, lw=0.8, zorder=1.0, label="desired path x_d"))
            self.desired_mark: Line2D | None = new_line(
                left, dim, tracks.desired[:1], color=PATH_COLOR, marker="x", ms=8, mew=2.0,
                linestyle="none", zorder=5.0, label="x_d(t)")
        else:
            self.desired_mark = None
        self.arm_lines: list[Line2D] = []
        self.axis_lines: list[Line2D | None] = []
        for arm, ax, side in ((virtual, left, 0), (leader, left, 0), (follower, right, 1)):
            self.arm_lines.append(new_line(
                ax, dim, arm.points[0], color=arm.color, alpha=arm.alpha,
                linestyle=arm.linestyle, lw=arm.linewidth, marker="o", ms=5.0,
                zorder=arm.zorder, label=arm.label))
            self.axis_lines.append(None if arm.tool_axes is None else new_line(
                ax, dim, self._side_axis(arm, 0, side), color=arm.color, alpha=arm.alpha,
                lw=1.5, zorder=arm.zorder))
        self.trails = {
            "x_m": new_line(left, dim, tracks.tips["x_m"][:1], color=leader.color, lw=1.0,
                         alpha=0.7, zorder=2.5, label="leader tip trail"),
            "x": new_line(right, dim, tracks.tips["x"][:1], color=follower.color, lw=1.0,
                       alpha=0.7, zorder=2.5, label="follower tip trail"),
        }
        ident = sc.workspace_map.identity
        self.marks = [
            new_line(right, dim, self.target[:1], color=LEADER_COLOR, marker="x", ms=9, mew=2.0,
                  linestyle="none", zorder=5.0,
                  label="leader x_m" if ident else "mapped leader A x_m + o"),
            new_line(right, dim, self.reference[:1], color=VIRTUAL_COLOR, marker="o", ms=9,
                  mfc="none", mew=1.5, linestyle="none", zorder=5.0,
                  label="virtual x_v" if ident else "reference A x_v + o"),
        ]
        handles = [self.arm_lines[1], self.arm_lines[0], self.trails["x_m"], self.arm_lines[2],
                   self.trails["x"], *self.marks, *static,
                   *([self.desired_mark] if self.desired_mark is not None else [])]
        legend = fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8,
                            frameon=False, bbox_to_anchor=(0.5, 0.0))
        m = sc.workspace_map
        how = ("identity map" if ident else "map: scale " + ", ".join(
            f"{v:.3g}" for v in sorted(set(m.scale))) + (f", yaw {m.yaw:.3g} rad" if m.yaw
                                                         else ""))
        titles = [
            fig.text(0.02, 0.95, f"leader: {_arm_name(sc.leader)}, reach "
                     f"{reach(sc.leader):.3g} m", fontsize=10, va="top"),
            fig.text(0.52, 0.95, f"follower: {_arm_name(sc.follower)}, reach "
                     f"{reach(sc.follower):.3g} m ({how})", fontsize=10, va="top"),
            fig.text(0.02, 0.995, f"{sc.name} ({sc.simulation.mode}), speed {speed:.3g}x "
                     "real time", fontsize=8, color="0.3", va="top"),
        ]
        self.stamp = fig.text(0.84, 0.995, "", fontsize=12, family="monospace", va="top")
        self.fig = fig
        self.static = [*static, legend, *titles]
        self.artists = [self.stamp, *self.arm_lines, *self.trails.values(), *self.marks,
                        *[a for a in self.axis_lines if a is not None],
                        *([self.desired_mark] if self.desired_mark is not None else [])]
        self.frozen = False

    def _side_axis(self, arm: ArmTrack, i: int, side: int) -> Array:
        assert arm.tool_axes is not None
        tip = arm.points[i][-1]
        return np.vstack([tip, tip + self.tool_lens[side] * arm.tool_axes[i]])

    def freeze(self) -> None:
        """Draw the parts that do not move once; show them as an image from then on."""
        if not self.frozen:
            freeze_figure(self.fig, self.artists, self.static, self.axes)
            self.frozen = True

    def update(self, i: int) -> list[Artist]:
        """Move every artist to frame ``i``."""
        tr, dim = self.tracks, self.tracks.dim
        for (arm, line, axis), side in zip(zip(tr.arms, self.arm_lines, self.axis_lines,
                                               strict=True), (0, 0, 1), strict=True):
            set_points(line, dim, arm.points[i])
            if axis is not None:
                set_points(axis, dim, self._side_axis(arm, i, side))
        for name, line in self.trails.items():
            set_points(line, dim, trail_points(tr, name, i, self.trail_s))
        set_points(self.marks[0], dim, self.target[i : i + 1])
        set_points(self.marks[1], dim, self.reference[i : i + 1])
        if self.desired_mark is not None:
            set_points(self.desired_mark, dim, tr.desired[i : i + 1])
        self.stamp.set_text(f"t = {float(tr.t_frames[i]):.2f} s")
        return self.artists


def _arm_name(model: Any) -> str:
    """``ur5`` for a URDF arm, ``Planar2 1 m + 1 m`` for a two-link one."""
    urdf = getattr(model, "urdf", None)
    if isinstance(urdf, str):
        return urdf if "/" not in urdf else urdf.rsplit("/", 1)[-1]
    a1, a2 = getattr(model, "a1", None), getattr(model, "a2", None)
    return f"two-link {a1:g} m + {a2:g} m" if a1 is not None else type(model).__name__
