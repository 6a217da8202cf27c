"""A rerun recording of a finished run: the three arms in 3-D and the errors, scrubbable.

Reads a run directory written by ``armsync run`` (through the loaders of
:mod:`armsync.outputs.animate_scene`, so the same files, checks and messages as ``armsync
animate``) and writes ``recording.rrd`` there, for the rerun viewer (``rerun
DIR/recording.rrd``). On the timeline ``sim_time`` (simulated seconds):

- ``world/leader``, ``world/virtual``, ``world/follower``: each arm's polyline from the
  base through the joints to the tool point (``skeleton``, line strip) and its joints
  (``joints``, points), at the view rate (default 50 Hz), in the animation's colours;
  the virtual manipulator of Eq. (8), (10), (11) and (19) of [1]_ (the leader's
  kinematics at ``q_v``) is the translucent ghost. URDF arms also get their link meshes
  (:mod:`armsync.outputs.view_meshes`) under ``links/<geometry>``, placed per frame by a
  ``Transform3D``. The leader and the follower have a trail of their tool point over the
  last :data:`~armsync.outputs.animate_scene.TRAIL_VIDEO_S` s (``trail``).
- ``world/desired_path`` (static) and ``world/desired`` (the point ``x_d(t)``).
- With a ``[mapping]`` that is not the identity, ``world/follower/mapped_leader`` and
  ``world/follower/reference``: the points ``A x_m + o`` (what the follower synchronizes
  with) and ``A x_v + o`` (its reference) in the follower's space, at the view rate.
- ``plots/position_error/{sync,estimate}``: ``|x - x_m|`` and ``|x_v - x_m|`` over the
  position coordinates (and ``plots/orientation_error/...`` for pose coordinates), as
  ``metrics.json`` defines them (:func:`armsync.outputs.plots.error_rows`: with a ``[mapping]``
  the sync error is ``|x - (A x_m + o)|``), and ``plots/torque/{leader,follower}``:
  ``tau_m`` (``n_m`` joints) and ``tau`` (``n``), at every sample.

The file is written to a temporary name and renamed when complete (:mod:`armsync.atomic`).

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE
   Conference on Decision and Control, 2007.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import to_rgba

from armsync.analysis.metrics import error_norm, follower_view
from armsync.atomic import render_atomic
from armsync.errors import InputError
from armsync.models.base import Array, coordinate_groups
from armsync.outputs.animate_scene import (
    FOLLOWER_COLOR,
    LEADER_COLOR,
    PATH_COLOR,
    PATH_MAX_POINTS,
    TRAIL_VIDEO_S,
    VIRTUAL_COLOR,
    Tracks,
    check_run_directory,
    every,
    frame_times,
    interp,
    load_tracks,
    trail_points,
)
from armsync.outputs.plots import error_rows
from armsync.outputs.view_meshes import ArmMeshes, arm_meshes, mesh_archetype, placements
from armsync.results.result import Result

#: The file written into the run directory.
RECORDING_FILE = "recording.rrd"
#: Poses of the arms per simulated second; the plots keep every sample.
DEFAULT_RATE_HZ = 50.0
#: Most poses of each arm (a higher rate over a long run is spread out to this many).
MAX_POSES = 20_000
TIMELINE = "sim_time"
APPLICATION_ID = "armsync"
#: Entity name, joint signal and arm of each of the animation's tracks, in their order.
ARMS = (("virtual", "q_v", "leader"), ("leader", "q_m", "leader"),
        ("follower", "q", "follower"))
#: Most points of one trail at one frame.
TRAIL_POINTS = 50
#: Radii of the skeleton lines and of the joints, as fractions of the arms' largest extent.
LINE_RADIUS = 0.004
JOINT_RADIUS = 0.01

_EXTRA = "pip install 'armsync[view]'"


def rgba(color: str, alpha: float = 1.0) -> tuple[int, int, int, int]:
    """A matplotlib colour as rerun's 8-bit RGBA."""
    r, g, b, a = to_rgba(color, alpha)
    return (round(255 * r), round(255 * g), round(255 * b), round(255 * a))


def _rerun() -> Any:
    try:
        import rerun
    except ImportError:
        raise InputError(f"armsync view needs the optional extra: {_EXTRA} "
                         "(rerun-sdk)") from None
    return rerun


@dataclass(frozen=True)
class Recording:
    """What :func:`write_recording` wrote."""

    path: Path
    samples: int
    frames: int
    rate_hz: float
    notes: tuple[str, ...]

    def summary(self) -> str:
        """Two lines for the command line: the file, and how to open it."""
        size = self.path.stat().st_size / 1e6
        notes = "; ".join(self.notes) if self.notes else "skeletons only (no URDF arms)"
        return (f"wrote {self.path} ({size:.1f} MB: {self.samples} samples, {self.frames} "
                f"poses at {self.rate_hz:g} Hz; {notes})\n  open it with: rerun {self.path}")


def write_recording(directory: Path, *, rate_hz: float = DEFAULT_RATE_HZ) -> Recording:
    """Write ``recording.rrd`` of the run in ``directory`` (module docstring).

    Parameters
    ----------
    directory : Path
        A run directory written by ``armsync run``.
    rate_hz : float
        Poses of the arms per simulated second (the plots have every sample); at most
        :data:`MAX_POSES` poses are written, evenly spread over the run.

    Returns
    -------
    Recording
        The file and what is in it.

    Raises
    ------
    InputError
        Without rerun-sdk (the message names the extra), for a directory that is not a
        run directory or has malformed files (as ``armsync animate``), or a bad rate.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise InputError(f"rate: must be a positive number, got {rate_hz!r}")
    rr = _rerun()
    directory = Path(directory)
    check_run_directory(directory)
    tracks = load_tracks(directory, lambda t0, t1: frame_times(
        t0, t1, fps=rate_hz, speed=1.0, max_frames=MAX_POSES))
    sc = tracks.scenario
    meshes: dict[str, ArmMeshes | None] = {}
    notes = []
    for arm in ("leader", "follower"):
        model = getattr(sc, arm)
        if getattr(model, "kind", None) == "urdf":
            meshes[arm], note = arm_meshes(model)
            notes.append(f"{arm} {note}")

    def render(tmps: list[Path]) -> None:
        rec = rr.RecordingStream(APPLICATION_ID)
        rec.save(tmps[0], default_blueprint=_blueprint(rr, tracks))
        try:
            _log(rr, rec, tracks, meshes)
            rec.flush()
        finally:
            rec.disconnect()

    (path,) = render_atomic([directory / RECORDING_FILE], render)
    t_frames = tracks.t_frames
    if len(t_frames) == MAX_POSES:  # capped: the rate of the poses written
        rate_hz = min(rate_hz, (len(t_frames) - 1) / float(t_frames[-1] - t_frames[0]))
    return Recording(path, len(tracks.t), len(t_frames), rate_hz, tuple(notes))


def _run(tracks: Tracks) -> Result:
    """The run's signals as a :class:`Result`, for :func:`error_rows`, :func:`follower_view`.

    They read only the scenario and the signals; a view reads no ``metrics.json``, so the
    status and the wall time are not known here.
    """
    return Result(tracks.scenario, tracks.t, tracks.signals, "ok", None, math.nan)


def _groups(tracks: Tracks) -> list[tuple[str, slice, str]]:
    return [(f"{name}_error", part, unit)
            for name, part, unit in coordinate_groups(tracks.scenario.leader)]


def _blueprint(rr: Any, tracks: Tracks) -> Any:
    """The layout the viewer opens with: the arms left, the plots right."""
    rrb = rr.blueprint
    plots = [rrb.TimeSeriesView(origin=f"plots/{group}", name=f"{group.replace('_', ' ')} "
                                f"[{unit}]") for group, _, unit in _groups(tracks)]
    plots.append(rrb.TimeSeriesView(origin="plots/torque", name="joint torques [N m]"))
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin="world", name=f"{tracks.scenario.name}: leader, virtual, "
                          "follower"),
        rrb.Vertical(*plots), column_shares=[3, 2]), collapse_panels=True)


def _log(rr: Any, rec: Any, tracks: Tracks, meshes: dict[str, ArmMeshes | None]) -> None:
    """Everything of the recording, static parts first."""
    frames = [rr.TimeColumn(TIMELINE, duration=tracks.t_frames)]
    extent = float(np.max(np.ptp(tracks.reach, axis=0)))
    radius = LINE_RADIUS * max(extent, 1e-3)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, strict=True)
    path_style = {"colors": [rgba(PATH_COLOR)], "radii": [0.5 * radius]}
    rec.log("world/desired_path", rr.LineStrips3D([every(tracks.path, PATH_MAX_POINTS)],
                                                  **path_style), static=True, strict=True)
    rec.log("world/desired", rr.Points3D.from_fields(colors=[rgba(PATH_COLOR)],
                                                     radii=[JOINT_RADIUS * extent]),
            static=True, strict=True)
    rec.send_columns("world/desired", indexes=frames,
                     columns=rr.Points3D.columns(positions=tracks.desired), strict=True)
    for track, (name, signal, arm) in zip(tracks.arms, ARMS, strict=True):
        assert track.label.startswith(name), (track.label, name)  # the animation's order
        color = rgba(track.color, track.alpha)
        base = f"world/{name}"
        rec.log(f"{base}/skeleton", rr.LineStrips3D.from_fields(colors=[color], radii=[radius]),
                static=True, strict=True)
        rec.send_columns(f"{base}/skeleton", indexes=frames,
                         columns=rr.LineStrips3D.columns(strips=track.points), strict=True)
        rec.log(f"{base}/joints", rr.Points3D.from_fields(
            colors=[color], radii=[JOINT_RADIUS * extent]), static=True, strict=True)
        joints = rr.Points3D.columns(positions=np.vstack(track.points))
        rec.send_columns(f"{base}/joints", indexes=frames, strict=True,
                         columns=joints.partition([len(p) for p in track.points]))
        if name != "virtual":
            tip = "x_m" if name == "leader" else "x"
            trail = [trail_points(tracks, tip, i, TRAIL_VIDEO_S, TRAIL_POINTS)
                     for i in range(len(tracks.t_frames))]
            rec.log(f"{base}/trail", rr.LineStrips3D.from_fields(
                colors=[color], radii=[0.5 * radius]), static=True, strict=True)
            rec.send_columns(f"{base}/trail", indexes=frames, strict=True,
                             columns=rr.LineStrips3D.columns(strips=trail))
        arm_mesh = meshes.get(arm)
        if arm_mesh is not None and arm_mesh.meshes:
            q_frames = interp(tracks.t_frames, tracks.t, tracks.signals[signal])
            _log_meshes(rr, rec, f"{base}/links", arm_mesh, q_frames, color, frames)
    if not tracks.scenario.workspace_map.identity:
        _log_mapped(rr, rec, tracks, frames, JOINT_RADIUS * extent)
    _log_plots(rr, rec, tracks)


def _log_mapped(rr: Any, rec: Any, tracks: Tracks, frames: list[Any], radius: float) -> None:
    """``A x_m + o`` and ``A x_v + o`` (:func:`follower_view`) at the frames."""
    view = follower_view(_run(tracks))
    part = coordinate_groups(tracks.scenario.follower)[0][1]
    k = min(part.stop - part.start, 3)
    for entity, name, color in (("mapped_leader", "x_m", LEADER_COLOR),
                                ("reference", "x_v", VIRTUAL_COLOR)):
        pts = np.zeros((len(tracks.t), 3))
        pts[:, :k] = view[name][:, part][:, :k]
        base = f"world/follower/{entity}"
        rec.log(base, rr.Points3D.from_fields(colors=[rgba(color)], radii=[radius]),
                static=True, strict=True)
        rec.send_columns(base, indexes=frames, strict=True, columns=rr.Points3D.columns(
            positions=interp(tracks.t_frames, tracks.t, pts)))


def _log_meshes(rr: Any, rec: Any, base: str, arm: ArmMeshes, q_frames: Array,
                color: tuple[int, int, int, int], frames: list[Any]) -> None:
    """Each mesh once (static), and its placement at each frame."""
    p, R = placements(arm, q_frames)
    for g, mesh in enumerate(arm.meshes):
        entity = f"{base}/{mesh.name}"
        rec.send_columns(entity, indexes=frames, strict=True, columns=rr.Transform3D.columns(
            translation=p[:, g], mat3x3=R[:, g]))
        rec.log(f"{entity}/mesh", *mesh_archetype(rr, mesh, color), static=True, strict=True)


def _log_plots(rr: Any, rec: Any, tracks: Tracks) -> None:
    """The error norms and the joint torques at every sample."""
    samples = [rr.TimeColumn(TIMELINE, duration=tracks.t)]
    s = tracks.signals
    colors = {"sync": FOLLOWER_COLOR, "estimate": VIRTUAL_COLOR}
    rows = [r for r in error_rows(_run(tracks)) if r.name in colors]
    for group, part, _ in _groups(tracks):
        for name, label, sig, (a, b), _ in rows:
            entity = f"plots/{group}/{name}"
            rec.log(entity, rr.SeriesLines(colors=[rgba(colors[name])], names=[f"|{label}|"]),
                    static=True, strict=True)
            rec.send_columns(entity, indexes=samples, strict=True,
                             columns=rr.Scalars.columns(scalars=error_norm(sig, a, b, part)))
    for arm, signal in (("leader", "tau_m"), ("follower", "tau")):
        tau = s[signal]
        n = tau.shape[1]
        entity = f"plots/torque/{arm}"
        rec.log(entity, rr.SeriesLines(names=[f"{signal}_{j + 1}" for j in range(n)]),
                static=True, strict=True)
        rec.send_columns(entity, indexes=samples, strict=True, columns=rr.Scalars.columns(
            scalars=tau.reshape(-1)).partition([n] * len(tau)))
