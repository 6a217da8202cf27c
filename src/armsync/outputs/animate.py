"""Animation of a finished run: the leader, the virtual manipulator and the follower.

Reads a run directory written by ``armsync run`` (``scenario.toml`` and
``timeseries.csv``) and draws, frame by frame, in the arms' common base frame:

- the leader (joints ``q_m``) and the follower (joints ``q``) as solid polylines from
  the base through the joints to the tool point, and the virtual manipulator of
  Eq. (8), (10), (11) and (19) of [1]_ (the leader's kinematics at the estimated joints
  ``q_v``) as a translucent dashed ghost;
- the desired path ``x_d`` (all of it, thin, and the current desired point) and a short
  trail of the leader's and the follower's tool point;
- the simulated time and a legend, on fixed axes that hold every arm over the run.

Two-link arms and URDF arms with planar coordinates get a 2-D view (the base x-y
plane); URDF arms with ``pose-zyx`` coordinates get a 3-D view, with the tool z axis
drawn as a short line at each tool point. The leader and the follower of a scenario
share the base frame: their tool coordinates are each in its own base frame, and the
bases are both at the origin.

The output is ``animation.gif`` (:class:`armsync.outputs.video.GifWriter`: Pillow's GIF encoder,
one 256-colour palette, each frame appended to the file as it is drawn) and, where the
``imageio-ffmpeg`` package (extra ``video``) is installed, ``animation.mp4``
(``FFMpegWriter``, H.264, with the ffmpeg binary that package bundles). ``FuncAnimation``
updates the artists of one figure in place for each frame; what does not move is drawn
once and put back as pixels. Both files are written atomically.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE
   Conference on Decision and Control, 2007.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.animation import AbstractMovieWriter, FFMpegWriter, FuncAnimation

from armsync.atomic import render_atomic
from armsync.errors import InputError
from armsync.models.base import Array
from armsync.outputs.animate_scene import (
    DPI,
    GIF_FILE,
    MP4_FILE,
    TIMESERIES_FILE,
    Progress,
    check_run_directory,
    frame_times,
    load_tracks,
    scene_palette,
)
from armsync.outputs.animate_sides import scene_for
from armsync.outputs.video import FanOutWriter, GifWriter, ffmpeg_exe
from armsync.results.timeseries import read_timeseries, timeseries_file


def _time_range(path: Path) -> tuple[float, float]:
    """Times of the first and the last row of ``timeseries.csv``, without reading it all."""
    if path.suffix == ".parquet":  # columnar: reading it is quick
        t, _ = read_timeseries(path)
        return float(t[0]), float(t[-1])
    with open(path, "rb") as f:
        f.readline()
        first = f.readline()
        size = f.seek(0, 2)
        block = 1 << 14
        while True:
            f.seek(max(0, size - block))
            lines = [line for line in f.read().splitlines() if line.strip()]
            if block >= size or len(lines) > 1:
                break
            block *= 4
    try:
        if not first.strip() or len(lines) < 2:
            raise InputError("no samples")
        return float(first.split(b",")[0]), float(lines[-1].split(b",")[0])
    except ValueError as exc:
        raise InputError(f"{path}: no samples or not a table of numbers ({exc})") from None


def effective_speed(t_frames: Array, fps: float, speed: float) -> float:
    """Simulated seconds per second of video of the frames ``t_frames`` played at ``fps``.

    ``speed`` itself, unless ``max_frames`` capped the frames (then the video is faster).
    """
    if len(t_frames) < 2:
        return speed
    return max(speed, float(t_frames[-1] - t_frames[0]) * fps / (len(t_frames) - 1))


def frame_count(directory: Path, *, fps: float = 25.0, speed: float = 1.0,
                max_frames: int | None = None) -> int:
    """Number of frames that :func:`animate` renders for the run in ``directory``.

    It reads only the first and the last row of ``timeseries.csv``; the parameters and
    the errors are those of :func:`animate`.
    """
    _check_options(fps, speed, max_frames)
    directory = Path(directory)
    check_run_directory(directory)
    t0, t1 = _time_range(timeseries_file(directory) or directory / TIMESERIES_FILE)
    return len(frame_times(t0, t1, fps=fps, speed=speed, max_frames=max_frames))


def _check_options(fps: float, speed: float, max_frames: int | None) -> None:
    if not (math.isfinite(fps) and fps > 0.0):
        raise InputError(f"fps: must be a positive number, got {fps!r}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise InputError(f"speed: must be a positive number, got {speed!r}")
    if max_frames is not None and max_frames < 1:
        raise InputError(f"max_frames: must be at least 1, got {max_frames!r}")


def animate(directory: Path, *, fps: float = 25.0, speed: float = 1.0,
            max_frames: int | None = None, mp4: bool = True,
            progress: Progress | None = None) -> dict[str, Path]:
    """Write ``animation.gif`` (and ``animation.mp4``) of the run in ``directory``.

    Parameters
    ----------
    directory : Path
        A run directory written by ``armsync run``: ``scenario.toml`` and
        ``timeseries.csv`` are read.
    fps : float
        Frames per second of video.
    speed : float
        Simulated seconds per second of video: the run is resampled at ``fps / speed``
        frames per simulated second (see :func:`frame_times`).
    max_frames : int, optional
        Most frames; a longer run gets this many, evenly spaced.
    mp4 : bool
        Also write ``animation.mp4``, where ``imageio-ffmpeg`` is installed.
    progress : callable, optional
        ``progress(done, total)`` once per frame, ``done = 1 .. total``, where
        ``total`` is :func:`frame_count`.

    Returns
    -------
    dict of str to Path
        ``{"gif": path}``, and ``"mp4"`` where that was written.

    Raises
    ------
    ValueError
        If ``directory`` is not a run directory (the message names the missing file),
        a file in it is malformed, or an option is out of range.

    Notes
    -----
    The GIF writer appends each frame to the file as it is drawn and holds only the
    previous one, so memory does not grow with the number of frames (the paper run,
    376 frames: 151 MiB peak RSS; 3001 frames: 156 MiB; it was 362 MiB and 1936 MiB).
    The run's time series is still read whole: about 0.6 kB a sample of the paper's
    39 columns (180 MiB for a 300 s run at 1 kHz).
    """
    _check_options(fps, speed, max_frames)
    directory = Path(directory)
    check_run_directory(directory)
    tracks = load_tracks(directory, lambda t0, t1: frame_times(
        t0, t1, fps=fps, speed=speed, max_frames=max_frames))
    scene = scene_for(tracks, effective_speed(tracks.t_frames, fps, speed))
    scene.freeze()
    n_frames = len(tracks.t_frames)
    exe = ffmpeg_exe() if mp4 else None
    outputs = {"gif": directory / GIF_FILE}
    if exe is not None:
        outputs["mp4"] = directory / MP4_FILE
    anim = FuncAnimation(scene.fig, scene.update, frames=n_frames, init_func=lambda: [],
                         blit=False, repeat=False, cache_frame_data=False)

    def step(i: int, _n: int | None) -> None:
        if progress is not None:
            progress(i + 1, n_frames)

    def render(tmps: list[Path]) -> None:
        palette = scene_palette(scene, sorted({0, n_frames // 2, n_frames - 1}))
        writers: list[tuple[AbstractMovieWriter, Path]] = [(GifWriter(fps, palette), tmps[0])]
        if exe is not None:
            writers.append((FFMpegWriter(fps=fps,  # type: ignore[arg-type]
                                         codec="h264", extra_args=["-crf", "23"]), tmps[1]))
        with matplotlib.rc_context():
            if exe is not None:
                matplotlib.rcParams["animation.ffmpeg_path"] = exe
            anim.save(str(tmps[0]), writer=FanOutWriter(writers, fps), dpi=DPI,
                      progress_callback=step)

    written = render_atomic(list(outputs.values()), render)
    return dict(zip(outputs, written, strict=True))


def frame_png(directory: Path, time_s: float, out: Path, *, speed: float = 1.0) -> Path:
    """Draw :func:`animate`'s picture of the run in ``directory`` at ``time_s`` as a PNG.

    ``time_s`` is clipped to the run; ``speed`` sets the trail length as in
    :func:`animate`. Returns ``out``, written atomically.
    """
    directory = Path(directory)
    check_run_directory(directory)
    tracks = load_tracks(directory, lambda t0, t1: np.array([min(max(time_s, t0), t1)]))
    scene = scene_for(tracks, speed)
    scene.update(0)
    render_atomic([Path(out)], lambda tmps: scene.fig.savefig(tmps[0], dpi=DPI))
    return Path(out)
