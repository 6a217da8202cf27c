"""Parts of the animation frames shared by both scenes: the arms' axes, the still image.

Shared by the one-frame scene (:mod:`armsync.outputs.animate_scene`) and the side-by-side one
(:mod:`armsync.outputs.animate_sides`).
"""

from __future__ import annotations

from typing import Any

from matplotlib.artist import Artist
from matplotlib.figure import Figure


def arm_axes(fig: Figure, rect: tuple[float, float, float, float], dim: int, lo: Any,
             hi: Any) -> Any:
    """Axes for an arm in ``rect`` of ``fig``: 3-D (``dim = 3``) or 2-D, limits ``lo..hi``."""
    ax: Any = fig.add_axes(rect, projection="3d" if dim == 3 else None)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if dim == 3:
        ax.set_zlim(lo[2], hi[2])
        ax.set_zlabel("z [m]")
        ax.set_box_aspect(tuple(hi - lo))
        ax.view_init(elev=25.0, azim=-60.0)
    else:
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
    return ax


def freeze_figure(fig: Figure, moving: list[Artist], static: list[Artist],
                  axes: list[Any]) -> None:
    """Draw ``fig`` without its ``moving`` artists once and show that as an image.

    The ``static`` artists and the ``axes`` (frame, panes) are hidden from then on: each
    frame redraws only what moves over the image (:class:`Background`).
    """
    for a in moving:
        a.set_visible(False)
    canvas = fig.canvas
    canvas.draw()
    background = Background(canvas.copy_from_bbox(fig.bbox))  # type: ignore[attr-defined]
    for a in moving:
        a.set_visible(True)
    for a in static:
        a.set_visible(False)
    for ax in axes:
        ax.set_axis_off()
        ax.patch.set_visible(False)
    fig.add_artist(background)


class Background(Artist):
    """Pixels saved from an Agg canvas, put back as they were (below everything else)."""

    def __init__(self, region: Any) -> None:
        super().__init__()
        self.region = region
        self.set_zorder(-1.0)

    def draw(self, renderer: Any) -> None:
        """Copy the saved pixels into the renderer's buffer."""
        if self.get_visible():
            renderer.restore_region(self.region)
