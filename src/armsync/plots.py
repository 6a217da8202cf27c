"""Figures: the paper's Figure 2 (3 rows x 2 columns of error components)."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from armsync.atomic import write_atomic  # noqa: E402
from armsync.result import Result  # noqa: E402

#: Legend names of the two components of a planar operational space.
COMPONENT_NAMES = ("x component", "y component")

#: Rows of Figure 2: (label, position pair, velocity pair).
FIGURE2_ROWS = (
    ("x - x_m", ("x", "x_m"), ("dx", "dx_m")),
    ("x_v - x_m", ("x_v", "x_m"), ("dx_v", "dx_m")),
    ("x - x_v", ("x", "x_v"), ("dx", "dx_v")),
)


def figure2(result: Result) -> Figure:
    """Figure 2 of the paper: total, virtual and coordination errors, both components."""
    fig, axes = plt.subplots(3, 2, figsize=(10, 8.5), sharex=True, squeeze=False)
    t = result.t
    for row, (label, pos, vel) in enumerate(FIGURE2_ROWS):
        for col, (pair, unit, prefix) in enumerate(((pos, "m", ""), (vel, "m/s", "d"))):
            ax = axes[row][col]
            err = result[pair[0]] - result[pair[1]]
            for i in range(err.shape[1]):
                name = COMPONENT_NAMES[i] if err.shape[1] == 2 else f"component {i + 1}"
                ax.plot(t, err[:, i], lw=1.0, label=name)
            ax.axhline(0.0, color="0.6", lw=0.5)
            sym = label if not prefix else "d/dt(" + label + ")"
            ax.set_ylabel(f"{sym} [{unit}]")
            ax.grid(True, alpha=0.3)
            if row == 0:
                ax.set_title("positions" if col == 0 else "velocities")
                ax.legend(loc="upper right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    status = "" if result.status == "ok" else f"  [stopped: {result.status} at " \
        f"{result.failure.t_s if result.failure else result.t_end_s:.3f} s]"
    fig.suptitle(f"{result.scenario.name} ({result.scenario.simulation.mode}){status}")
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: Path, dpi: int = 120) -> Path:
    """Atomically save ``fig`` as PNG and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return write_atomic(path, lambda f: f.write(buf.getvalue()))
