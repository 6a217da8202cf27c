"""Interactive figures of a sweep's table: the main metrics against each swept parameter.

One figure per numeric swept parameter (a vector parameter gives one per component; a
sweep with none is plotted against the point index), with one panel per metric of
:data:`METRICS`. Points are coloured by status (:data:`armsync.outputs.palette.STATUS_COLORS`);
a failed point has no metrics and is drawn as a cross at the bottom of each panel.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from typing import Any

import plotly.graph_objects as go
from plotly.subplots import make_subplots

from armsync.outputs import palette

#: Prefix of the table's columns that hold a point's overrides (as JSON text).
OVERRIDE = "override."


def _max_follower_torque(row: dict[str, Any]) -> float | None:
    value = _decode(row.get("max_abs_joint_torque_Nm.follower"))
    if isinstance(value, list) and value and all(_is_number(v) for v in value):
        return max(abs(float(v)) for v in value)
    return None


def _column(name: str) -> Callable[[dict[str, Any]], float | None]:
    def get(row: dict[str, Any]) -> float | None:
        v = row.get(name)
        return float(v) if isinstance(v, int | float) and not isinstance(v, bool) \
            and math.isfinite(v) else None
    return get


#: The metrics plotted: (label, unit, value of a row or None).
METRICS: tuple[tuple[str, str, Callable[[dict[str, Any]], float | None]], ...] = (
    ("RMS |x - x_m| over the window", "m", _column("errors.sync.position.rms")),
    ("|x - x_m| at the end", "m", _column("errors.sync.position.at_end")),
    ("peak follower |torque|", "N m", _max_follower_torque),
)

#: Units of the scenario fields a sweep commonly varies (docs/scenarios.md lists all);
#: a field not here is shown without one.
FIELD_UNITS = {
    "simulation.t_end": "s", "simulation.sample_rate_hz": "Hz",
    "sensors.noise_std": "rad", "sensors.delay_s": "s", "sensors.jitter_s": "s",
    "sensors.velocity_filter_hz": "Hz", "sensors.rate_hz": "Hz",
    "virtual.L1": "1/s", "virtual.L2": "1/s²", "leader_control.K_p": "1/s²",
    "leader_control.K_d": "1/s", "follower_control.K_p": "N/m",
    "follower_control.K_d": "N s/m", "follower_control.Lambda": "1/s",
    "follower.m_p": "kg", "leader.m_p": "kg", "follower.payload_mass": "kg",
    "initial.x_m": "m", "initial.x_v": "m", "initial.x": "m",
}


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _decode(v: Any) -> Any:
    """A table cell: the JSON text of an override or a list, or the value itself."""
    if isinstance(v, str):
        try:
            return json.loads(v)
        except ValueError:
            return v
    return v


def unit_of(field: str) -> str:
    """Unit of scenario field ``field`` (``table.key``), or ``""`` where not known."""
    return FIELD_UNITS.get(field, "")


def swept_axes(rows: Sequence[dict[str, Any]]) -> list[tuple[str, str, list[float]]]:
    """``(label, unit, value per row)`` of each numeric swept parameter that varies.

    A list of numbers gives one axis per component (``initial.x_m[1]``, ...); text,
    booleans and nested lists are not axes.
    """
    axes = []
    for col in dict.fromkeys(c for r in rows for c in r if c.startswith(OVERRIDE)):
        field = col.removeprefix(OVERRIDE)
        values = [_decode(r.get(col)) for r in rows]
        if all(_is_number(v) for v in values):
            comps = [(field, [float(v) for v in values])]
        elif all(isinstance(v, list) and v and all(_is_number(x) for x in v) for v in values) \
                and len({len(v) for v in values}) == 1:
            comps = [(f"{field}[{i + 1}]", [float(v[i]) for v in values])
                     for i in range(len(values[0]))]
        else:
            continue
        axes += [(label, unit_of(field), xs) for label, xs in comps if len(set(xs)) > 1]
    return axes


def _point_text(row: dict[str, Any]) -> str:
    """Hover text naming a point: index, repetition, seed, every override, the error."""
    head = f"point {row.get('point')} rep {row.get('rep')} (seed {row.get('seed')})"
    lines = [head] + [f"{c.removeprefix(OVERRIDE)} = {_decode(v)}" for c, v in row.items()
                      if c.startswith(OVERRIDE)]
    if row.get("error"):
        lines.append(f"error: {str(row['error'])[:120]}")
    return "<br>".join(lines)


def _log_axes(n: int) -> list[dict[str, Any]]:
    names = ["yaxis"] + [f"yaxis{i}" for i in range(2, n + 1)]
    return [dict(type="buttons", direction="right", x=1.0, y=1.3, xanchor="right",
                 buttons=[dict(label=scale, method="relayout",
                               args=[{f"{a}.type": scale for a in names}])
                          for scale in ("linear", "log")])]


def _figure(rows: Sequence[dict[str, Any]], label: str, unit: str, xs: list[float],
            title: str) -> go.Figure:
    fig = make_subplots(rows=1, cols=len(METRICS), horizontal_spacing=0.08,
                        subplot_titles=[f"{m} [{u}]" for m, u, _ in METRICS])
    statuses = list(dict.fromkeys(str(r.get("status")) for r in rows))
    texts = [_point_text(r) for r in rows]
    xunit = f" {unit}" if unit else ""
    all_positive = True
    for col, (metric, munit, value) in enumerate(METRICS, start=1):
        ys = [value(r) for r in rows]
        shown = [y for y in ys if y is not None]
        bottom = min(shown) if shown else 0.0
        all_positive &= all(y > 0 for y in shown)
        for status in statuses:
            idx = [i for i, r in enumerate(rows) if str(r.get("status")) == status]
            failed = [i for i in idx if ys[i] is None]
            drawn = [i for i in idx if ys[i] is not None]
            for sel, cross in ((drawn, False), (failed, True)):
                if not sel:
                    continue
                y_text = f"- {munit} (no metrics: drawn at the bottom)" if cross \
                    else f"%{{y:.4g}} {munit}"
                fig.add_trace(go.Scatter(
                    x=[xs[i] for i in sel], y=[bottom if cross else ys[i] for i in sel],
                    text=[texts[i] for i in sel], mode="markers", name=status,
                    legendgroup=status, showlegend=col == 1 and not (cross and drawn),
                    marker=dict(color=palette.STATUS_COLORS.get(status, "#000000"), size=8,
                                symbol="x" if cross else "circle", opacity=0.8),
                    hovertemplate=f"%{{text}}<br>{label} = %{{x:.4g}}{xunit}<br>{metric} = "
                                  f"{y_text}<extra>{status}</extra>"), row=1, col=col)
        fig.update_xaxes(title_text=f"{label} [{unit}]" if unit else label, row=1, col=col)
    positive_x = all(x > 0 for x in xs)
    if positive_x and max(xs) / min(xs) >= 100:
        fig.update_xaxes(type="log")
    if all_positive:
        fig.update_yaxes(type="log")
    fig.update_layout(title=title, template="plotly_white", hovermode="closest", height=420,
                      margin=dict(l=60, r=20, t=110, b=50), legend=dict(orientation="h", y=-0.25,
                                                                       title="status"),
                      updatemenus=_log_axes(len(METRICS)))
    return fig


def sweep_figures(rows: Sequence[dict[str, Any]]) -> list[go.Figure]:
    """The main metrics against each swept parameter (or the point index), by status."""
    if not rows:
        return []
    axes = swept_axes(rows) or [("point", "", [float(r.get("point") or 0) for r in rows])]
    return [_figure(rows, label, unit, xs, f"the sweep's metrics against {label}")
            for label, unit, xs in axes]
