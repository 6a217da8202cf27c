"""Interactive (plotly) figures of an output directory; every one zooms and pans."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from armsync.analysis.metrics import error_norm, follower_view
from armsync.models.base import Array, coordinate_groups
from armsync.outputs import palette
from armsync.outputs.plots import component_names, error_rows
from armsync.results.result import Result

#: Most points per trace; longer series are strided (the PNG figures keep every sample).
MAX_POINTS = 6000
#: Line styles of joints 1, 2, ... of one arm (the arm's colour tells leader and follower).
JOINT_DASHES = ("solid", "dash", "dot", "dashdot", "longdash", "longdashdot")

_LOG_BUTTONS = [dict(type="buttons", direction="right", x=1.0, y=1.12, xanchor="right",
                     buttons=[dict(label=scale, method="relayout", args=["yaxis.type", scale])
                              for scale in ("linear", "log")])]


def _stride(n: int) -> int:
    return max(1, math.ceil(n / MAX_POINTS))


def _layout(fig: go.Figure, title: str, y_title: str, x_title: str = "t [s]") -> go.Figure:
    fig.update_layout(title=title, template="plotly_white", hovermode="x unified",
                      margin=dict(l=60, r=20, t=60, b=50), height=420,
                      legend=dict(orientation="h", y=-0.2))
    fig.update_xaxes(title_text=x_title)
    fig.update_yaxes(title_text=y_title)
    return fig


def error_norms(result: Result) -> list[go.Figure]:
    """‖x − x_m‖, ‖x_v − x_m‖, ‖x − x_v‖ against time, per coordinate group.

    The pairs of ``metrics.json`` (:func:`armsync.outputs.plots.error_rows`): with a ``[mapping]``
    the sync and coordination errors are against the mapped ``A x_m + o``, ``A x_v + o``.
    """
    t = result.t
    k = _stride(t.size)
    figs = []
    for group, part, unit in coordinate_groups(result.scenario.leader):
        fig = go.Figure()
        for name, label, sig, (a, b), _ in error_rows(result):
            norm = error_norm(sig, a, b, part)
            fig.add_trace(go.Scatter(x=t[::k], y=norm[::k], name=f"{name}: |{label}|",
                                     mode="lines", hovertemplate=f"t = %{{x:.3f}} s<br>|{label}| "
                                     f"= %{{y:.4g}} {unit}<extra>{name}</extra>"))
        _layout(fig, f"{group} error norms (zoom: drag; reset: double-click)", f"[{unit}]")
        fig.update_layout(updatemenus=_LOG_BUTTONS)
        figs.append(fig)
    return figs


def error_components(result: Result) -> go.Figure:
    """The paper's Figure 2: every component of each error pair, positions and velocities.

    Rows as :func:`armsync.outputs.plots.error_rows` (x - x_m, x_v - x_m, x - x_v; mapped as in
    ``metrics.json``); columns the positions [m] then the velocities [m/s], per coordinate
    group (an orientation adds its angles [rad] and rates [rad/s]), as in ``figure2.png``.
    """
    t = result.t
    k = _stride(t.size)
    n = result["x"].shape[1]
    groups = coordinate_groups(result.scenario.leader)
    rows = error_rows(result)
    cols = [(g, False) for g in groups] + [(g, True) for g in groups]
    titles = [f"d/dt({r.label}) [{unit}/s]" if rate else f"{r.label} [{unit}]"
              for r in rows for (_, _, unit), rate in cols]
    fig = make_subplots(rows=3, cols=len(cols), shared_xaxes=True, vertical_spacing=0.07,
                        horizontal_spacing=0.06, subplot_titles=titles)
    for row, (_, label, sig, pos, vel) in enumerate(rows, start=1):
        for col, ((group, part, unit), rate) in enumerate(cols, start=1):
            a, b = vel if rate else pos
            diff = sig[a][:, part] - sig[b][:, part]
            sym, u = (f"d/dt({label})", f"{unit}/s") if rate else (label, unit)
            for i, comp in enumerate(component_names(group, part, n)):
                fig.add_trace(go.Scatter(
                    x=t[::k], y=diff[::k, i], mode="lines", name=comp,
                    legendgroup=f"{group}-{i}", showlegend=row == 1 and not rate,
                    line=dict(color=palette.COMPONENTS[i]),
                    hovertemplate=f"t = %{{x:.3f}} s<br>{sym}, {comp} = %{{y:.4g}} {u}"
                                  "<extra></extra>"), row=row, col=col)
    _layout(fig, "error components (the paper's Figure 2: positions, then velocities)", "")
    fig.update_yaxes(title_text=None)
    fig.update_xaxes(title_text=None)
    for col in range(1, len(cols) + 1):
        fig.update_xaxes(title_text="t [s]", row=3, col=col)
    fig.update_layout(height=760, hovermode="closest", legend=dict(orientation="h", y=-0.1))
    return fig


def tip_paths(result: Result) -> go.Figure:
    """Tips of leader, virtual manipulator and follower, and the desired path.

    The x-y plane; for 3-D positions also the x-z plane beside it. With a ``[mapping]``
    also the mapped leader ``A x_m + o`` and reference ``A x_v + o``
    (:func:`~armsync.analysis.metrics.follower_view`), in the follower's space.
    """
    k = _stride(result.t.size)
    part = coordinate_groups(result.scenario.leader)[0][1]
    planes = [(0, 1, "x-y")] + ([(0, 2, "x-z")] if part.stop - part.start == 3 else [])
    fig = make_subplots(rows=1, cols=len(planes), subplot_titles=[p for *_, p in planes])
    styles: list[tuple[Mapping[str, Array], str, str, str, str, str]] = [
        (result.signals, name, name, label, dash, palette.ARM_COLORS[name])
        for name, label, dash in (("x_d", "desired x_d", "dot"), ("x_m", "leader x_m", "solid"),
                                  ("x_v", "virtual x_v", "dash"), ("x", "follower x", "solid"))]
    if not result.scenario.workspace_map.identity:
        view = follower_view(result)
        styles += [(view, "x_m", "A x_m", "mapped leader A x_m + o", "dashdot", palette.LEADER),
                   (view, "x_v", "A x_v", "reference A x_v + o", "longdash", palette.VIRTUAL)]
    for col, (a, b, _) in enumerate(planes, start=1):
        for sig, name, group, label, dash, color in styles:
            pts = sig[name]
            fig.add_trace(go.Scatter(
                x=pts[::k, a], y=pts[::k, b], mode="lines", name=label, legendgroup=group,
                showlegend=col == 1, line=dict(dash=dash, color=color),
                hovertemplate=f"x = %{{x:.4f}} m<br>{'yz'[b - 1]} = %{{y:.4f}} m"
                              f"<extra>{label}</extra>"), row=1, col=col)
        fig.update_xaxes(title_text="x [m]", row=1, col=col)
        fig.update_yaxes(title_text=f"{'yz'[b - 1]} [m]", row=1, col=col,
                         scaleanchor=f"x{col if col > 1 else ''}", scaleratio=1)
    fig.update_layout(title="tip paths", template="plotly_white", hovermode="closest",
                      margin=dict(l=60, r=20, t=60, b=50), height=420,
                      legend=dict(orientation="h", y=-0.2))
    return fig


def torques(result: Result) -> go.Figure:
    """Joint torques of leader (``n_m`` joints) and follower (``n`` joints)."""
    t = result.t
    k = _stride(t.size)
    fig = go.Figure()
    for name, arm, color in (("tau_m", "leader", palette.LEADER),
                             ("tau", "follower", palette.FOLLOWER)):
        for i in range(result[name].shape[1]):
            fig.add_trace(go.Scatter(
                x=t[::k], y=result[name][::k, i], mode="lines", name=f"{arm} joint {i + 1}",
                line=dict(color=color, dash=JOINT_DASHES[i % len(JOINT_DASHES)]),
                hovertemplate=f"t = %{{x:.3f}} s<br>{name}_{i + 1} = %{{y:.4g}} N m"
                              f"<extra>{arm} joint {i + 1}</extra>"))
    return _layout(fig, "joint torques", "[N m]")


def comparison_bars(rows: Sequence[dict[str, Any]], column: str, title: str, unit: str,
                    log: bool = False) -> go.Figure:
    """Median of ``column`` per velocity source and sensing condition.

    A linear axis from zero (heights compare as ratios) unless ``log``.
    """
    sources = list(dict.fromkeys(r["source"] for r in rows))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    fig = go.Figure()
    for s in sources:
        med, n = [], []
        for c in conditions:
            vals = [r[column] for r in rows if r["source"] == s and r["condition"] == c
                    and r["status"] == "ok" and isinstance(r[column], float)]
            med.append(float(np.median(vals)) if vals else None)
            n.append(len(vals))
        fig.add_trace(go.Bar(x=conditions, y=med, name=s, customdata=n,
                             hovertemplate=f"%{{x}}<br>median {column} = %{{y:.4g}} {unit}"
                                           f"<br>n = %{{customdata}} runs<extra>{s}</extra>"))
    _layout(fig, f"median over seeds: {title}", f"[{unit}]", "sensing condition")
    fig.update_layout(barmode="group", hovermode="closest")
    if log:
        fig.update_yaxes(type="log")
    else:
        fig.update_yaxes(rangemode="tozero")
    return fig


def gain_sweep_lines(rows: Sequence[dict[str, Any]]) -> go.Figure:
    """Empirical bounds against the gain scale k, per K_p/K_d rule (log-log)."""
    fig = go.Figure()
    rules = list(dict.fromkeys(r["kp_kd_rule"] for r in rows))
    for n, rule in enumerate(rules):
        pts = [r for r in rows if r["kp_kd_rule"] == rule]
        for col, label in (("bound_estimate_m", "sup |x_v - x_m|"),
                           ("bound_sync_m", "sup |x - x_m|")):
            # the rules share L1, L2, so their estimate lines coincide: dash and marker tell
            fig.add_trace(go.Scatter(x=[r["k"] for r in pts], y=[r[col] for r in pts],
                                     mode="lines+markers", name=f"{rule}: {label}",
                                     hovertemplate=f"k = %{{x:.4g}} (L1 = L2 = k I)<br>{label} = "
                                                   f"%{{y:.4g}} m<extra>{rule}</extra>",
                                     line=dict(dash=("solid", "dash", "dot")[n % 3]),
                                     marker=dict(symbol=("circle", "x", "square")[n % 3],
                                                 size=9)))
    _layout(fig, "empirical bounds against the gain scale", "[m]", "k (L1 = L2 = k I)")
    fig.update_xaxes(type="log")
    fig.update_yaxes(type="log")
    fig.update_layout(hovermode="closest")
    return fig
