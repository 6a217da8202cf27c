"""Figures: the paper's Figure 2 (3 rows x 2 columns of error components)."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from collections.abc import Mapping, Sequence  # noqa: E402
from typing import Any, NamedTuple  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import FuncFormatter, NullFormatter  # noqa: E402

from armsync.analysis.lyapunov import LyapunovSeries  # noqa: E402
from armsync.analysis.metrics import ERROR_PAIRS, follower_view  # noqa: E402
from armsync.atomic import write_atomic  # noqa: E402
from armsync.models.base import Array, coordinate_groups  # noqa: E402
from armsync.outputs import palette  # noqa: E402
from armsync.results.result import Result  # noqa: E402

#: Legend names of the two components of a planar operational space.
COMPONENT_NAMES = ("x component", "y component")

#: Rows of Figure 2: (label, position pair, velocity pair), the error pairs of
#: ``metrics.json`` (:data:`armsync.analysis.metrics.ERROR_PAIRS`) in their order.
FIGURE2_ROWS = tuple((f"{pos[0]} - {pos[1]}", pos, vel) for pos, vel in ERROR_PAIRS.values())


class ErrorRow(NamedTuple):
    """One error pair as ``metrics.json`` defines it, with the signals it is formed from.

    ``name`` is the metric (``sync``, ``estimate``, ``coordination``); ``label`` the pair
    (``x - x_m``; ``x - (A x_m + o)`` where ``[mapping]`` is not the identity);
    ``signals`` the run's (``estimate``) or :func:`~armsync.analysis.metrics.follower_view`;
    ``pos`` and ``vel`` the signal names of the position and velocity pairs.
    """

    name: str
    label: str
    signals: Mapping[str, Array]
    pos: tuple[str, str]
    vel: tuple[str, str]


def error_rows(result: Result) -> list[ErrorRow]:
    """The rows of Figure 2 (:data:`FIGURE2_ROWS`) with the definitions of ``metrics.json``.

    ``sync`` and ``coordination`` compare ``x`` with the leader and the virtual
    manipulator mapped into the follower's space (:func:`follower_view`, the map of the
    follower's reference), ``estimate`` stays in the leader's space. Without
    ``[mapping]`` the view is the recorded signals and the labels are ``x - x_m``, ...
    """
    identity = result.scenario.workspace_map.identity
    view = follower_view(result)
    rows = []
    for name, (label, pos, vel) in zip(ERROR_PAIRS, FIGURE2_ROWS, strict=True):
        mapped = name != "estimate"  # as compute_metrics: x against the mapped leader
        if mapped and not identity:
            label = f"{pos[0]} - (A {pos[1]} + o)"
        rows.append(ErrorRow(name, label, view if mapped else result.signals, pos, vel))
    return rows


def component_names(group: str, part: slice, n: int) -> list[str]:
    """Legend names of the components ``part`` of coordinate group ``group`` (``n`` in all)."""
    if group == "position" and n == 2:
        return list(COMPONENT_NAMES)
    if group == "position":
        return ["x", "y", "z"][: part.stop - part.start]
    if part.stop - part.start == 3:
        return ["alpha (Z)", "beta (Y)", "gamma (X)"]
    return ["phi (Z)"]


def figure2(result: Result) -> Figure:
    """Figure 2 of the paper: total, virtual and coordination errors, every component.

    Rows :func:`error_rows` (as ``metrics.json``: against the mapped leader where the
    scenario has a ``[mapping]``). Columns: positions, then velocities; for arms with an
    orientation the position and orientation coordinates get separate panels.
    """
    groups = coordinate_groups(result.scenario.leader)
    n = result["x"].shape[1]
    cols = [(g, "") for g in groups] + [(g, "d") for g in groups]
    fig, axes = plt.subplots(3, len(cols), figsize=(5 * len(cols), 8.5), sharex=True,
                             squeeze=False)
    t = result.t
    for row, (_, label, sig, pos, vel) in enumerate(error_rows(result)):
        for col, ((group, part, unit), prefix) in enumerate(cols):
            ax = axes[row][col]
            pair = pos if not prefix else vel
            err = (sig[pair[0]] - sig[pair[1]])[:, part]
            for i, name in enumerate(component_names(group, part, n)):
                ax.plot(t, err[:, i], lw=1.0, label=name, color=palette.COMPONENTS[i])
            ax.axhline(0.0, color="0.6", lw=0.5)
            sym = label if not prefix else "d/dt(" + label + ")"
            ax.set_ylabel(f"{sym} [{unit if not prefix else unit + '/s'}]")
            ax.grid(True, alpha=0.3)
            if row == 0:
                kind = "velocities" if prefix else "positions"
                ax.set_title((f"{group} rate" if prefix else group) if len(groups) > 1 else kind)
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


def lyapunov_figure(series: LyapunovSeries, title: str) -> Figure:
    """V_v, V_e, V (log scale) and their analytic derivatives against numerical ones."""
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True, squeeze=False)
    adaptive = series.V_theta is not None  # V_e then holds V_theta of the adaptive law
    rows = (("V_v (13)", series.V_v, series.dV_v, series.dV_v_numeric, "(14)"),
            ("V_e+V_theta (29)" if adaptive else "V_e (29)", series.V_e, series.dV_e,
             series.dV_e_numeric, "(30) + (A2)" if adaptive else "(30)"),
            ("V (32)", series.V, series.dV, series.dV_numeric, "(35)"))
    for i, (name, V, dV, dVn, eq) in enumerate(rows):
        axes[i][0].semilogy(series.t, np.maximum(V, 1e-300), lw=1.0)
        axes[i][0].set_ylabel(name)
        axes[i][1].plot(series.t, dV, lw=1.0, label=f"analytic {eq}")
        axes[i][1].plot(series.t, dVn, lw=0.8, ls="--", label="numerical")
        axes[i][1].set_ylabel(f"d/dt {name.split()[0]}")
        axes[i][1].set_yscale("symlog", linthresh=1e-6)
        axes[i][1].legend(fontsize=8, loc="upper right")
        for ax in axes[i]:
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def gain_sweep_figure(rows: Sequence[dict[str, Any]], title: str,
                      slopes_by_column: dict[str, dict[str, float | None]]) -> Figure:
    """Empirical bounds against k on log-log axes, with fitted slopes; failures marked x.

    ``slopes_by_column[column][rule]`` is the fitted log-log slope
    (:func:`armsync.studies.gain_sweep.fitted_slopes`).
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), squeeze=False)
    panels = (("bound_estimate_m", "sup ||x_v - x_m|| [m]"), ("bound_sync_m",
                                                               "sup ||x - x_m|| [m]"))
    for ax, (col, label) in zip(axes[0], panels, strict=True):
        slopes = slopes_by_column.get(col, {})
        for rule, marker in (("fixed", "o"), ("design", "s")):
            pts = [r for r in rows if r["kp_kd_rule"] == rule and r[col]]
            if not pts:
                continue
            ok = [r for r in pts if r["status"] == "ok"]
            bad = [r for r in pts if r["status"] != "ok"]
            slope = slopes.get(rule)
            lab = f"K_p, K_d {rule}" + (f" (slope {slope:.2f})" if slope is not None else "")
            ax.loglog([r["k"] for r in ok], [r[col] for r in ok], marker=marker, label=lab)
            if bad:
                ax.loglog([r["k"] for r in bad], [r[col] for r in bad], "x", ms=10, color="red",
                          label=f"{rule}: stopped early")
        ax.set_xlabel("k  (L1 = L2 = k I)")
        ax.set_ylabel(label + " over [10, 25] s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def comparison_figure(rows: Sequence[dict[str, Any]], med: dict[tuple[str, str], float],
                      window: tuple[float, float]) -> Figure:
    """Median RMS sync error per velocity source (bars) and sensing condition (groups).

    The axis starts at zero, so bar heights compare as ratios.
    """
    conds = list(dict.fromkeys(r["condition"] for r in rows))
    srcs = list(dict.fromkeys(r["source"] for r in rows))
    fig, ax = plt.subplots(figsize=(10, 4.5))
    width = 0.8 / len(srcs)
    for i, s in enumerate(srcs):
        ax.bar([j + i * width for j in range(len(conds))],
               [med.get((s, c), float("nan")) for c in conds], width, label=s)
    ax.set_xticks([j + 0.4 - width / 2 for j in range(len(conds))], conds)
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel(f"median RMS |x - x_m| over [{window[0]:g}, {window[1]:g}] s [m]")
    ax.legend(fontsize=8, ncol=min(len(srcs), 5), loc="upper center",
              bbox_to_anchor=(0.5, -0.08), frameon=False)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def robustness_figure(table: Sequence[dict[str, Any]], title: str) -> Figure:
    """Median sync RMS against the model error, one panel per drive and Lambda.

    One line per law (solid: no payload, dashed: with payload); a cross marks a group in
    which a run did not complete (its median is over the completed runs).
    """
    panels = sorted({(t["drive"], t["Lambda"]) for t in table}, key=str)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6), squeeze=False,
                             sharey=True)
    laws = sorted({t["law"] for t in table})
    colours = dict(zip(laws, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    markers = dict(zip(laws, "osv^D", strict=False))  # overlapping laws stay visible
    for ax, (drive, lam) in zip(axes[0], panels, strict=True):
        for law in laws:
            for payload in sorted({t["payload_kg"] for t in table}):
                rows = sorted((t for t in table if (t["drive"], t["Lambda"], t["law"],
                                                    t["payload_kg"]) == (drive, lam, law,
                                                                         payload)),
                              key=lambda t: t["error"])
                if not rows:
                    continue
                x = [100 * t["error"] for t in rows]
                y = [t["rms_median_m"] for t in rows]
                ax.plot(x, y, "-" if payload == 0 else "--", marker=markers[law], ms=4,
                        mfc="none", color=colours[law],
                        label=f"{law}" + (f", +{payload:g} kg" if payload else ""))
                bad = [(xi, yi) for xi, yi, t in zip(x, y, rows, strict=True)
                       if t["completed"] < t["runs"]]
                if bad:
                    ax.plot(*zip(*bad, strict=True), "x", color=colours[law], ms=9, mew=2)
        ax.set_yscale("log")
        ax.set_title(f"{drive} drive, Λ = {lam:g}")
        ax.set_xlabel("model error ±p [%]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("median sync RMS |x - x_m| [m]")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def frontier_figure(gs: Sequence[dict[str, Any]], limits: dict[str, float],
                    best: dict[tuple[str, str], dict[str, Any] | None]) -> Figure:
    """One panel per condition: RMS sync error against torque total variation, log-log.

    ``gs`` are the groups of :func:`armsync.analysis.frontier.mark_fronts`: one curve per
    source through its bandwidths (a single marker for a source without one), the Pareto
    front ringed in black, each source's best bandwidth as a star, the torque limit of the
    rule as a dashed line. Failed groups are left out.
    """
    conds = list(dict.fromkeys(g["condition"] for g in gs))
    srcs = list(dict.fromkeys(g["source"] for g in gs))
    cols = min(4, len(conds))
    rows = -(-len(conds) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows + 0.8), squeeze=False)
    for k, c in enumerate(conds):
        ax = axes[k // cols][k % cols]
        for i, s in enumerate(srcs):
            pts = sorted((g for g in gs if g["condition"] == c and g["source"] == s
                          and g["failed"] == 0),
                         key=lambda g: -1.0 if g["bandwidth_rad_s"] is None
                         else g["bandwidth_rad_s"])
            if not pts:
                continue
            colour = f"C{i % 10}"
            ax.plot([g["torque_tv_Nm_per_s"] for g in pts], [g["sync_rms_m"] for g in pts],
                    "o-", color=colour, ms=4, lw=1.2, label=s)
            front = [g for g in pts if g.get("on_front")]
            ax.plot([g["torque_tv_Nm_per_s"] for g in front], [g["sync_rms_m"] for g in front],
                    "o", ms=9, mfc="none", mec="black", mew=1.0)
            b = best.get((c, s))
            if b is not None:
                ax.plot([b["torque_tv_Nm_per_s"]], [b["sync_rms_m"]], "*", ms=12, color=colour,
                        mec="black", mew=0.5)
        if not any(g["condition"] == c and g["failed"] == 0 for g in gs):
            ax.text(0.5, 0.5, "no run finished\n(statuses in frontier.csv)", ha="center",
                    va="center", transform=ax.transAxes, fontsize=9, color="0.3")
        if np.isfinite(limits.get(c, np.nan)):
            ax.axvline(limits[c], color="0.4", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
        ax.tick_params(axis="y", which="minor", labelsize=7)
        ax.set_title(c, fontsize=10)
        ax.grid(True, which="both", alpha=0.25)
        if k % cols == 0:
            ax.set_ylabel("RMS |x - x_m| [m]")
        if k // cols == rows - 1:
            ax.set_xlabel("torque total variation [N m/s]")
    for k in range(len(conds), rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    legend: dict[str, Any] = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(lab, h)
    fig.legend(list(legend.values()), list(legend), loc="lower center",
               ncol=min(len(srcs), 6), fontsize=8, frameon=False)
    fig.suptitle("each source through its bandwidths: ring = Pareto front, star = best "
                 "under the torque limit (dashed)", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    return fig
