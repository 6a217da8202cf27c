"""The robustness study of a model-error sweep (``armsync sweep paper-model-error``).

Groups the sweep's rows by law, error size and the other swept conditions and gives, per
group, how many runs completed, the sync error over the window (median and worst) and at
the end, and the largest follower torque; the point where a law breaks is the smallest
error size at which a run of that condition does not complete. Written by the sweep
command as ``DIR/robustness.md`` and ``DIR/robustness.png`` (the report embeds both).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np

#: The sweep column of the drawn error size, and the swept conditions a group is cut by.
ERROR = "override.follower_control.model.error"
CONDITIONS = ("override.follower.drive", "override.follower_control.Lambda",
              "override.follower.m_p")
LAW = "override.follower_control.law"


def is_model_error_sweep(rows: Sequence[dict[str, Any]]) -> bool:
    """Whether the rows come from a sweep over the controller's model error."""
    return bool(rows) and all(ERROR in r for r in rows)


def _value(row: dict[str, Any], key: str, default: Any) -> Any:
    raw = row.get(key)
    return default if raw is None else json.loads(raw)


def _peak_torque(row: dict[str, Any]) -> float:
    raw = row.get("max_abs_joint_torque_Nm.follower")
    vals = json.loads(raw) if isinstance(raw, str) else raw
    vals = [v for v in (vals or []) if v is not None]
    return max(vals) if vals else math.nan


def base_condition(base_raw: dict[str, Any]) -> tuple[Any, ...]:
    """``(drive, Lambda, payload kg, law)`` of the sweep's base scenario table."""
    fol, fc = base_raw.get("follower", {}), base_raw.get("follower_control", {})
    lam = fc.get("Lambda", 0.1)
    return (fol.get("drive", "voltage"), lam if isinstance(lam, int | float) else str(lam),
            fol.get("m_p", 0.0), fc.get("law", "paper"))


def condition_of(row: dict[str, Any], base: tuple[Any, ...]) -> tuple[Any, ...]:
    """``(drive, Lambda, payload kg, law)`` of a row: its overrides, else the base's."""
    return (*(_value(row, key, default) for key, default in zip(CONDITIONS, base,
                                                                 strict=False)),
            _value(row, LAW, base[3]))


def robustness_table(rows: Sequence[dict[str, Any]], base_raw: dict[str, Any]
                     ) -> list[dict[str, Any]]:
    """One row per condition x law x error size, sorted (``base_raw``: the sweep's base)."""
    base = base_condition(base_raw)
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(*condition_of(r, base), _value(r, ERROR, 0.0))].append(r)
    out = []
    for key in sorted(groups, key=str):
        g = groups[key]
        ok = [r for r in g if r.get("status") == "ok"]
        rms = [r["errors.sync.position.rms"] for r in ok
               if isinstance(r.get("errors.sync.position.rms"), float)]
        end = [r["errors.sync.position.at_end"] for r in ok
               if isinstance(r.get("errors.sync.position.at_end"), float)]
        out.append({"drive": key[0], "Lambda": key[1], "payload_kg": key[2], "law": key[3],
                    "error": key[4], "runs": len(g), "completed": len(ok),
                    "statuses": sorted({str(r.get("status")) for r in g}),
                    "rms_median_m": float(np.median(rms)) if rms else math.nan,
                    "rms_worst_m": max(rms) if rms else math.nan,
                    "end_median_m": float(np.median(end)) if end else math.nan,
                    "torque_peak_Nm": max(_peak_torque(r) for r in g)})
    return out


def breaking_points(table: Sequence[dict[str, Any]]) -> dict[tuple[Any, ...], float | None]:
    """The smallest error size at which a run does not complete, per condition and law."""
    out: dict[tuple[Any, ...], float | None] = {}
    for t in sorted(table, key=lambda t: t["error"]):
        key = (t["drive"], t["Lambda"], t["payload_kg"], t["law"])
        out.setdefault(key, None)
        if out[key] is None and t["completed"] < t["runs"]:
            out[key] = t["error"]
    return out


def markdown(table: Sequence[dict[str, Any]]) -> str:
    """The table and the breaking points as Markdown."""
    def num(v: float, fmt: str = ".4f") -> str:
        return "—" if not math.isfinite(v) else format(v, fmt)

    lines = ["| drive | Λ | payload [kg] | law | error ±p | completed | sync RMS median [m] "
             "| sync RMS worst [m] | at end median [m] | peak \\|τ\\| [N m] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| {t['drive']} | {t['Lambda']:g} | {t['payload_kg']:g} | {t['law']} | "
                     f"{t['error']:.0%} | {t['completed']}/{t['runs']} | "
                     f"{num(t['rms_median_m'])} | {num(t['rms_worst_m'])} | "
                     f"{num(t['end_median_m'])} | {num(t['torque_peak_Nm'], '.0f')} |")
    lines += ["", "Where each law breaks (smallest error size with a run that did not complete):",
              "", "| drive | Λ | payload [kg] | law | breaks at |", "|---|---|---|---|---|"]
    for (drive, lam, payload, law), p in breaking_points(table).items():
        lines.append(f"| {drive} | {lam:g} | {payload:g} | {law} | "
                     f"{'none up to the largest' if p is None else format(p, '.0%')} |")
    return "\n".join(lines) + "\n"
