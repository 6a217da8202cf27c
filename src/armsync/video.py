"""Movie writers for matplotlib animations: a one-palette GIF writer, a fan-out writer.

matplotlib's ``PillowWriter`` builds an adaptive palette per frame when it encodes
(about 25 ms a frame at 640 x 480); :class:`GifWriter` maps each frame onto one palette
made beforehand (about 4 ms). :class:`FanOutWriter` hands every frame to several
writers, so one ``FuncAnimation.save`` pass writes the GIF and the MP4.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from matplotlib.animation import AbstractMovieWriter, PillowWriter
from matplotlib.figure import Figure
from PIL import Image


class GifWriter(PillowWriter):
    """A ``PillowWriter`` that maps each frame onto one fixed palette as it grabs it.

    Left to itself, Pillow keeps every frame as RGB and builds an adaptive palette for
    each one when it encodes the GIF (about 25 ms a frame at 640 x 480); with one
    palette made beforehand from a few sample frames it costs about 4 ms a frame and a
    third of the memory (one byte a pixel).
    """

    def __init__(self, fps: float, palette: Image.Image) -> None:
        super().__init__(fps=fps)  # type: ignore[arg-type]  # any positive number works
        self.palette = palette
        self.frames: list[Image.Image] = []

    def setup(self, fig: Figure, outfile: Any, dpi: float | None = None) -> None:
        """Start a new GIF at ``outfile``."""
        super().setup(fig, outfile, dpi)
        self.frames = []

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        """Draw the figure and keep it as a frame on the palette."""
        self.frames.append(quantize(grab_rgb(self.fig, self.dpi, savefig_kwargs),
                                     self.palette))

    def finish(self) -> None:
        """Encode the GIF (looping, ``1000 / fps`` ms a frame)."""
        if not self.frames:
            raise ValueError("no frames to write")
        self.frames[0].save(self.outfile, format="GIF", save_all=True,
                            append_images=self.frames[1:], duration=round(1000.0 / self.fps),
                            loop=0)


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
        """Finish every writer (the GIF is encoded here)."""
        for writer, _ in self.writers:
            writer.finish()


def ffmpeg_exe() -> str | None:
    """The ffmpeg binary bundled with ``imageio-ffmpeg``, or None where not installed."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return str(imageio_ffmpeg.get_ffmpeg_exe())
