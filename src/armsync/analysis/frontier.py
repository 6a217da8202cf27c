"""Each velocity source at its best: bandwidth frontiers (``armsync compare --bandwidths``).

Pure functions on the rows of ``frontier.csv`` (those of
:func:`armsync.studies.comparison.run_frontier`): medians over seeds per source x
bandwidth x condition (:func:`groups`), the Pareto front of RMS sync error against torque
total variation per condition (:func:`pareto`, :func:`mark_fronts`), and each source's best
bandwidth under the stated rule of :func:`best_bandwidths`.

The rule: under each condition, the torque limit is ``factor`` times the oracle's median
torque total variation per second (:data:`DEFAULT_TV_FACTOR` = 3 by default); a source's
best bandwidth is the one whose median RMS sync error is smallest among its bandwidths
whose every run finished (status ``ok``) and whose median torque total variation stays at
or under that limit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

#: Default torque limit of the rule, as a multiple of the oracle's total variation.
DEFAULT_TV_FACTOR = 3.0
#: The columns whose medians over seeds :func:`groups` takes.
METRICS = ("sync_rms_m", "sync_peak_m", "velocity_rms_mps", "torque_peak_Nm",
           "torque_tv_Nm_per_s")
Key = tuple[str, float | None, str]


def _key(row: dict[str, Any]) -> Key:
    b = row.get("bandwidth_rad_s")
    return (row["source"], None if b is None else float(b), row["condition"])


def groups(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One dict per (source, bandwidth, condition), in the rows' order.

    Each has ``source``, ``bandwidth_rad_s`` (None for a source without one), ``condition``,
    ``n`` (runs), ``failed`` (runs whose status is not ``ok``) and the median over the
    ``ok`` runs of every column of :data:`METRICS` (NaN when none finished).
    """
    by: dict[Key, list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(_key(r), []).append(r)
    out = []
    for (source, bandwidth, condition), runs in by.items():
        ok = [r for r in runs if r["status"] == "ok"]
        g: dict[str, Any] = {"source": source, "bandwidth_rad_s": bandwidth,
                             "condition": condition, "n": len(runs),
                             "failed": len(runs) - len(ok)}
        for col in METRICS:
            vals = [float(r[col]) for r in ok if r.get(col) is not None]
            g[col] = float(np.median(vals)) if vals else math.nan
        out.append(g)
    return out


def pareto(points: Sequence[tuple[float, float]]) -> list[bool]:
    """Whether each ``(a, b)`` point is on the Pareto front, both minimized.

    A point is on the front when no other point is at most as large in both and smaller
    in one; a point with a NaN is never on it (nor does it dominate). Equal points are
    all on the front.
    """
    pts = [(float(a), float(b)) for a, b in points]
    finite = [math.isfinite(a) and math.isfinite(b) for a, b in pts]
    out = []
    for i, (a, b) in enumerate(pts):
        out.append(finite[i] and not any(
            finite[j] and a2 <= a and b2 <= b and (a2 < a or b2 < b)
            for j, (a2, b2) in enumerate(pts) if j != i))
    return out


def conditions_of(gs: Sequence[dict[str, Any]]) -> list[str]:
    """The conditions of ``gs``, in order of first appearance."""
    return list(dict.fromkeys(g["condition"] for g in gs))


def sources_of(gs: Sequence[dict[str, Any]]) -> list[str]:
    """The sources of ``gs``, in order of first appearance."""
    return list(dict.fromkeys(g["source"] for g in gs))


def mark_fronts(gs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """``gs`` with ``on_front``: on its condition's front of (torque TV, sync RMS).

    Only groups whose every run finished take part (a failed run is not a trade-off).
    """
    out = [dict(g) for g in gs]
    for c in conditions_of(out):
        members = [g for g in out if g["condition"] == c]
        pts = [(g["torque_tv_Nm_per_s"], g["sync_rms_m"]) if g["failed"] == 0
               else (math.nan, math.nan) for g in members]
        for g, on in zip(members, pareto(pts), strict=True):
            g["on_front"] = on
    return out


def tv_limits(gs: Sequence[dict[str, Any]], factor: float = DEFAULT_TV_FACTOR
              ) -> dict[str, float]:
    """Per condition, ``factor`` times the oracle's median torque TV (NaN without one)."""
    limits = {c: math.nan for c in conditions_of(gs)}
    for g in gs:
        if g["source"] == "oracle" and g["failed"] == 0:
            limits[g["condition"]] = factor * g["torque_tv_Nm_per_s"]
    return limits


def best_bandwidths(gs: Sequence[dict[str, Any]], factor: float = DEFAULT_TV_FACTOR
                    ) -> dict[tuple[str, str], dict[str, Any] | None]:
    """Per (condition, source), the group the rule of the module picks, or None.

    None: no bandwidth of the source finished every run within the condition's limit
    (:func:`tv_limits`).
    """
    limits = tv_limits(gs, factor)
    best: dict[tuple[str, str], dict[str, Any] | None] = {}
    for g in gs:
        key = (g["condition"], g["source"])
        best.setdefault(key, None)
        if g["failed"] or not g["torque_tv_Nm_per_s"] <= limits[g["condition"]]:
            continue
        old = best[key]
        if old is None or g["sync_rms_m"] < old["sync_rms_m"]:
            best[key] = g
    return best


def _b(g: dict[str, Any]) -> str:
    return "—" if g["bandwidth_rad_s"] is None else f"{g['bandwidth_rad_s']:g}"


def _num(v: float) -> str:
    return f"{v:.4g}" if math.isfinite(v) else "—"


def best_table(gs: Sequence[dict[str, Any]], factor: float = DEFAULT_TV_FACTOR
               ) -> list[list[str]]:
    """The best-bandwidth table as rows of cells: a header row, then one row per source.

    A cell is ``RMS sync [m] @ B [rad/s]``; ``none within limit`` when the rule picks nothing.
    The smallest per condition is marked with ``**``.
    """
    best = best_bandwidths(gs, factor)
    conds, srcs = conditions_of(gs), sources_of(gs)
    lowest = {c: min((g["sync_rms_m"] for (c2, _), g in best.items() if c2 == c and g),
                     default=math.nan) for c in conds}
    table = [["source", *conds]]
    for s in srcs:
        cells = [s]
        for c in conds:
            g = best.get((c, s))
            if g is None:
                cells.append("none within limit")
                continue
            cell = f"{_num(g['sync_rms_m'])} @ {_b(g)}"
            cells.append(f"**{cell}**" if g["sync_rms_m"] == lowest[c] else cell)
        table.append(cells)
    return table


def front_table(gs: Sequence[dict[str, Any]], condition: str) -> list[list[str]]:
    """Every group of ``condition`` as rows of cells (a header row first); front marked."""
    rows = [["source", "B [rad/s]", "n", "sync RMS [m]", "sync peak [m]", "estimate RMS [m/s]",
             "peak abs(tau) [N m]", "torque TV [N m/s]", "front"]]
    for g in mark_fronts(gs):
        if g["condition"] != condition:
            continue
        status = f"{g['failed']} of {g['n']} failed" if g["failed"] else ""
        rows.append([g["source"], _b(g), str(g["n"]), _num(g["sync_rms_m"]),
                     _num(g["sync_peak_m"]), _num(g["velocity_rms_mps"]),
                     _num(g["torque_peak_Nm"]), _num(g["torque_tv_Nm_per_s"]),
                     "yes" if g["on_front"] else status])
    return rows


def _md(table: list[list[str]]) -> str:
    lines = ["| " + " | ".join(table[0]) + " |", "|---" * len(table[0]) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in table[1:]]
    return "\n".join(lines) + "\n"


def rule_text(factor: float) -> str:
    """The rule of :func:`best_bandwidths` in one sentence."""
    return (f"best bandwidth: the smallest median RMS sync error among the bandwidths whose "
            f"runs all finished and whose median torque total variation is at most {factor:g} "
            f"x the oracle's under the same condition")


def markdown(rows: Sequence[dict[str, Any]], factor: float = DEFAULT_TV_FACTOR,
             title: str = "frontier") -> str:
    """``frontier.md``: the best-bandwidth table, then each condition's points and front."""
    gs = groups(rows)
    limits = tv_limits(gs, factor)
    parts = [f"# {title}\n", f"Medians over seeds. {rule_text(factor)}; the smallest per "
             "condition in bold.\n", "## Each source at its best: RMS sync error [m] @ "
             "bandwidth [rad/s]\n", _md(best_table(gs, factor))]
    for c in conditions_of(gs):
        parts += [f"## {c} (torque limit {_num(limits[c])} N m/s)\n", _md(front_table(gs, c))]
    return "\n".join(parts)
