"""Movie writers for matplotlib animations: a one-palette GIF writer, a fan-out writer.

matplotlib's ``PillowWriter`` keeps every frame until the end and builds an adaptive
palette per frame when it encodes (about 25 ms a frame at 640 x 480); :class:`GifWriter`
maps each frame onto one palette made beforehand (about 4 ms) and appends it to the file
as it is grabbed, so its memory does not grow with the frames. :class:`FanOutWriter`
hands every frame to several writers, so one ``FuncAnimation.save`` pass writes the GIF
and the MP4.
"""

from __future__ import annotations

import gc
import io
from pathlib import Path
from typing import Any, BinaryIO

from matplotlib.animation import AbstractMovieWriter
from matplotlib.figure import Figure
from PIL import GifImagePlugin, Image, ImageChops


class GifWriter(AbstractMovieWriter):
    """Writes a looping GIF frame by frame, each frame mapped onto one fixed palette.

    matplotlib's ``PillowWriter`` keeps every frame in memory and builds an adaptive
    palette for each one when it encodes the GIF (about 25 ms a frame at 640 x 480). This
    writer maps each frame onto one palette made beforehand from a few sample frames
    (about 4 ms a frame) and appends it to the file as it is grabbed, with Pillow's GIF
    encoder (``PIL.GifImagePlugin.getheader`` / ``getdata``): the global header with that
    palette and the loop extension before the first frame, then each frame as the
    rectangle that changed since the previous one (its unchanged pixels transparent),
    ``round(1000 / fps)`` ms long. It holds only the previous frame, so its memory does
    not grow with the number of frames.
    """

    def __init__(self, fps: float, palette: Image.Image) -> None:
        super().__init__(fps=fps)  # type: ignore[arg-type]  # any positive number works
        self.palette = palette
        self.duration_ms = round(1000.0 / fps)
        n_colours = len(palette.getpalette() or []) // 3
        #: Entries of the GIF's colour table (a power of 2): a transparent index is one.
        self.table_size = max(2, 1 << (n_colours - 1).bit_length())
        self.frames_written = 0
        self._file: BinaryIO | None = None
        self._previous: Image.Image | None = None

    def setup(self, fig: Figure, outfile: Any, dpi: float | None = None) -> None:
        """Start a new GIF at ``outfile`` (the file is opened here, written per frame)."""
        super().setup(fig, outfile, dpi)
        self.close()
        self._file = open(outfile, "wb")  # closed by finish()
        self.frames_written = 0

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        """Draw the figure, map it onto the palette and append it to the GIF."""
        self.write_frame(quantize(grab_rgb(self.fig, self.dpi, savefig_kwargs), self.palette))

    def write_frame(self, frame: Image.Image) -> None:
        """Append ``frame``, a ``"P"`` image on :attr:`palette`, to the GIF.

        The first frame sets the size and writes the header; a frame identical to the
        previous one is written as its top-left pixel, so that it still lasts one frame.
        """
        if self._file is None:
            raise ValueError("GifWriter.write_frame before setup")
        params: dict[str, Any] = {"duration": self.duration_ms}
        if self._previous is None:
            header, _ = GifImagePlugin.getheader(frame, info={"loop": 0})
            self._file.writelines(header)
            box: tuple[int, int, int, int] = (0, 0, *frame.size)
            part = frame
        elif frame.size != self._previous.size:
            raise ValueError(f"frame size {frame.size} differs from the first frame's "
                             f"{self._previous.size}")
        else:
            changed = ImageChops.subtract_modulo(frame, self._previous)
            box = changed.getbbox(alpha_only=False) or (0, 0, 1, 1)
            part = frame.crop(box)
            # as Pillow's own encoder does: the unchanged pixels of the rectangle become
            # a colour index the rectangle does not use, marked transparent (the previous
            # frame shows through), which compresses far better
            used = part.histogram()[: self.table_size]
            unused = [i for i, n in enumerate(used) if n == 0]
            if unused:
                params["transparency"] = unused[-1]
                part.paste(unused[-1], mask=changed.crop(box).point([255] + [0] * 255, "1"))
        chunks = GifImagePlugin.getdata(part, box[:2], **params)
        self._file.writelines(chunks)
        # getdata collects the bytes in a class it makes per call, a reference cycle:
        # free them now, and the class with them, so memory stays flat between gc runs
        chunks.clear()
        gc.collect(0)
        self._previous = frame
        self.frames_written += 1

    def finish(self) -> None:
        """Write the GIF trailer and close the file."""
        try:
            if self._file is not None and self._previous is None:
                raise ValueError("no frames to write")
            if self._file is not None:
                self._file.write(b";")
        finally:
            self.close()

    def close(self) -> None:
        """Close the file, if open (without the trailer: :meth:`finish` writes it)."""
        if self._file is not None:
            self._file.close()
        self._file = None
        self._previous = None


def grab_rgb(fig: Figure, dpi: float, savefig_kwargs: dict[str, Any] | None = None
             ) -> Image.Image:
    """The figure drawn at ``dpi`` as an RGB image."""
    buf = io.BytesIO()
    fig.savefig(buf, **{**(savefig_kwargs or {}), "format": "rgba", "dpi": dpi})
    w, h = fig.get_size_inches()
    size = (int(round(w * dpi)), int(round(h * dpi)))
    return Image.frombuffer("RGBA", size, buf.getvalue(), "raw", "RGBA", 0, 1).convert("RGB")


def quantize(image: Image.Image, palette: Image.Image) -> Image.Image:
    """``image`` on the colours of ``palette``, without dithering."""
    return image.quantize(palette=palette, dither=Image.Dither.NONE)


class FanOutWriter(AbstractMovieWriter):
    """Hands every frame to several movie writers, each writing its own file.

    ``FuncAnimation.save`` then updates each frame once (one ``progress`` call a frame)
    whatever the number of outputs; each writer's ``grab_frame`` draws the figure.
    """

    def __init__(self, writers: list[tuple[AbstractMovieWriter, Path]], fps: float) -> None:
        super().__init__(fps=fps)  # type: ignore[arg-type]  # any positive number works
        self.writers = writers

    def setup(self, fig: Figure, outfile: Any, dpi: float | None = None) -> None:
        """Set up every writer on its own file (``outfile`` is the first one's)."""
        super().setup(fig, outfile, dpi)
        for writer, path in self.writers:
            writer.setup(fig, str(path), dpi)

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        """Give the current frame to every writer."""
        for writer, _ in self.writers:
            writer.grab_frame(**savefig_kwargs)

    def finish(self) -> None:
        """Finish every writer (each closes its own file)."""
        for writer, _ in self.writers:
            writer.finish()


def ffmpeg_exe() -> str | None:
    """The ffmpeg binary bundled with ``imageio-ffmpeg``, or None where not installed."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return str(imageio_ffmpeg.get_ffmpeg_exe())
