"""armsync.outputs.video.GifWriter: a GIF written frame by frame, read back; flat memory."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

import armsync.outputs.animate_scene as anim
from armsync.outputs.animate import animate, effective_speed, frame_times
from armsync.outputs.run_dir import save_result
from armsync.outputs.video import GifWriter, grab_rgb, quantize
from tests.test_animate import shortened

T_END = 1.2
FPS, SPEED = 10.0, 1.0      # 13 frames
#: Frames of the synthetic movies, and their size [px].
FEW, MANY = 40, 400
SIZE = (320, 240)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("paper-stream")
    result = shortened("paper", T_END)
    assert result.status == "ok"
    save_result(result, directory)
    return directory


def palette_image() -> Image.Image:
    """A 256-colour palette: every colour distinct."""
    sheet = Image.new("RGB", (16, 16))
    sheet.putdata([(i, 255 - i, (37 * i) % 256) for i in range(256)])
    return sheet.quantize(colors=256)


def synthetic(k: int, palette: Image.Image) -> Image.Image:
    """Frame ``k``: a moving square on a plain background, on ``palette``."""
    im = Image.new("P", SIZE, 0)
    im.putpalette(palette.getpalette() or [])
    x = (7 * k) % (SIZE[0] - 20)
    im.paste(1 + k % 250, (x, 10 + k % 50, x + 20, 30 + k % 50))
    return im


def read_back(path: Path) -> tuple[list[np.ndarray], list[int], dict[str, object]]:
    """Every frame as RGB, every frame's duration [ms], the first frame's info."""
    frames, durations = [], []
    with Image.open(path) as im:
        info = dict(im.info)
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
            frames.append(np.asarray(im.convert("RGB")))
    return frames, durations, info


def live_pillow_blocks() -> int:
    """Image memory blocks Pillow holds now."""
    stats = Image.core.get_stats()  # type: ignore[attr-defined]
    return int(stats["allocated_blocks"] + stats["reused_blocks"] - stats["freed_blocks"])


def write_movie(path: Path, n: int, palette: Image.Image) -> tuple[GifWriter, int, int]:
    """Write ``n`` synthetic frames; the writer, the traced peak [B], Pillow's live blocks."""
    writer = GifWriter(FPS, palette)
    fig = Figure(figsize=(SIZE[0] / 100, SIZE[1] / 100), dpi=100)
    blocks0 = live_pillow_blocks()
    tracemalloc.start()
    try:
        writer.setup(fig, path, 100)
        for k in range(n):
            writer.write_frame(synthetic(k, palette))
        blocks = live_pillow_blocks() - blocks0
        writer.finish()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return writer, peak, blocks


def test_animation_gif_frames_are_the_scene_on_the_palette(run_dir: Path) -> None:
    paths = animate(run_dir, fps=FPS, speed=SPEED, mp4=False)
    frames, durations, info = read_back(paths["gif"])
    n = int(T_END * FPS / SPEED) + 1
    assert len(frames) == n
    assert durations == [round(1000.0 / FPS)] * n
    assert info["loop"] == 0
    assert frames[0].shape == (480, 640, 3)
    # the scene animate draws, at the same frames, on the same palette
    tracks = anim.load_tracks(run_dir, lambda t0, t1: frame_times(t0, t1, fps=FPS,
                                                                   speed=SPEED))
    scene = anim.Scene(tracks, effective_speed(tracks.t_frames, FPS, SPEED))
    scene.freeze()
    palette = anim.scene_palette(scene, sorted({0, n // 2, n - 1}))
    for k in (0, 1, n // 3, n - 1):
        scene.update(k)
        expected = quantize(grab_rgb(scene.fig, anim.DPI), palette).convert("RGB")
        assert np.array_equal(frames[k], np.asarray(expected)), k
    assert not np.array_equal(frames[1], frames[n - 1])


def test_streamed_gif_reads_back_frame_for_frame(tmp_path: Path) -> None:
    palette = palette_image()
    written = [synthetic(k, palette) for k in range(12)]
    written[5] = written[4].copy()  # an unchanged frame still lasts one frame
    full = Image.new("P", SIZE)  # every index: no colour left for transparency
    full.putpalette(palette.getpalette() or [])
    full.putdata([i % 256 for i in range(SIZE[0] * SIZE[1])])
    written.append(full)
    writer = GifWriter(FPS, palette)
    writer.setup(Figure(figsize=(3.2, 2.4), dpi=100), tmp_path / "m.gif", 100)
    for frame in written:
        writer.write_frame(frame)
    writer.finish()
    frames, durations, info = read_back(tmp_path / "m.gif")
    assert len(frames) == len(written) == writer.frames_written
    assert durations == [100] * len(written)
    assert info["loop"] == 0
    with Image.open(tmp_path / "m.gif") as im:
        assert im.size == SIZE
    for k, (got, frame) in enumerate(zip(frames, written, strict=True)):
        assert np.array_equal(got, np.asarray(frame.convert("RGB"))), k


def test_writer_memory_does_not_grow_with_frames(tmp_path: Path) -> None:
    palette = palette_image()
    _, peak_few, blocks_few = write_movie(tmp_path / "few.gif", FEW, palette)
    writer, peak_many, blocks_many = write_movie(tmp_path / "many.gif", MANY, palette)
    assert peak_many < 2 * peak_few, (peak_few, peak_many)
    # Pillow's pixel buffers (not traced): the previous frame only, however many frames
    assert blocks_many == blocks_few <= 2, (blocks_few, blocks_many)
    held = [v for v in vars(writer).values() if isinstance(v, (list, tuple, dict))
            and any(isinstance(x, Image.Image) for x in v)]
    assert held == []
    with Image.open(tmp_path / "many.gif") as im:
        assert im.n_frames == MANY


def test_no_frames_and_a_frame_of_another_size_are_errors(tmp_path: Path) -> None:
    palette = palette_image()
    writer = GifWriter(FPS, palette)
    fig = Figure(figsize=(3.2, 2.4), dpi=100)
    writer.setup(fig, tmp_path / "empty.gif", 100)
    with pytest.raises(ValueError, match="no frames"):
        writer.finish()
    writer.setup(fig, tmp_path / "sizes.gif", 100)
    writer.write_frame(synthetic(0, palette))
    with pytest.raises(ValueError, match="size"):
        writer.write_frame(synthetic(1, palette).crop((0, 0, 100, 100)))
    writer.finish()
