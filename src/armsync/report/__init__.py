"""``armsync report DIR``: one self-contained HTML page of any output directory.

The page holds the command that made the directory, the scenario as a table, the
metrics, interactive (zoomable) plotly figures of the time series or tables, every PNG
and GIF of the directory (embedded as data URIs), and the versions of armsync and its
dependencies. plotly.js is inlined, so the page opens offline.
"""

from __future__ import annotations

import datetime
from collections.abc import Callable
from pathlib import Path
from typing import Any

from armsync.atomic import write_text_atomic
from armsync.report import figures
from armsync.report.load import OutputDir, load_output_dir
from armsync.report.page import details, esc, image, page, plot, table
from armsync.report.sweep_figures import sweep_figures
from armsync.results.versions import installed_versions

#: Packages whose versions a report lists (those not installed are left out).
#: Packages a report lists besides those every result records (``RECORDED_PACKAGES``).
REPORT_PACKAGES = ("plotly", "tqdm")

__all__ = ["REPORT_PACKAGES", "build_report", "load_output_dir"]


def _flatten(prefix: str, value: Any, out: list[tuple[str, str, Any]]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
        return
    table_name, _, key = prefix.rpartition(".")
    out.append((table_name or "(top)", key, value))


def _scenario_section(d: OutputDir) -> tuple[str, str, str] | None:
    if d.scenario is None:
        return None
    rows: list[tuple[str, str, Any]] = []
    _flatten("", d.scenario, rows)
    return ("scenario", "Scenario", "<p>Every field of <code>scenario.toml</code> "
            "(re-runnable with <code>armsync run scenario.toml</code>).</p>"
            + table(("table", "field", "value"), [(a, b, _short(c)) for a, b, c in rows]))


def _short(value: Any) -> Any:
    if isinstance(value, list):
        return "[" + ", ".join(f"{v:.6g}" if isinstance(v, float) else str(v)
                               for v in value) + "]"
    return value


def _mapped(d: OutputDir) -> bool:
    """Whether the run's ``[mapping]`` is not the identity (its errors are against A x + o)."""
    return d.result is not None and not d.result.scenario.workspace_map.identity


def _sync_label(d: OutputDir) -> str:
    return "x − (A x_m + o)" if _mapped(d) else "x − x_m"


def _pairs_text(d: OutputDir) -> str:
    """The error pairs of ``metrics.json`` (:mod:`armsync.analysis.metrics`), in words."""
    if d.result is None or d.result.scenario.workspace_map.identity:
        return ("sync x − x<sub>m</sub>, estimate x<sub>v</sub> − x<sub>m</sub>, coordination "
                "x − x<sub>v</sub>")
    wm = d.result.scenario.workspace_map
    how = (f"scale {_short(list(wm.scale))}, offset {_short(list(wm.offset))} m, yaw "
           f"{wm.yaw:.6g} rad")
    return ("sync x − (A x<sub>m</sub> + o), estimate x<sub>v</sub> − x<sub>m</sub> (in the "
            "leader's space), coordination x − (A x<sub>v</sub> + o): the leader's "
            "x<sub>m</sub> and x<sub>v</sub> mapped into the follower's space by "
            f"<code>[mapping]</code>, y = A x + o ({how})")


def _metrics_section(d: OutputDir) -> tuple[str, str, str] | None:
    m = d.metrics
    if m is None:
        return None
    w0, w1 = m["window_s"]
    rows = []
    for name, err in m["errors"].items():
        for group, vals in err.items():
            rows.append((name, group, vals.get("peak"), vals.get("rms"), vals.get("at_25"),
                         vals.get("at_end")))
    body = (f"<p>Euclidean norms of the error pairs: {_pairs_text(d)}; peak and rms over "
            f"[{w0:g}, {w1:g}] s (clipped to the data).</p>"
            + table(("pair", "signal", "peak", "rms", "at 25 s", "at end"), rows))
    settle = m.get("settling_time_s") or {}
    body += table((f"settling of |{_sync_label(d)}| below", "time [s]"), list(settle.items()))
    tau = m.get("max_abs_joint_torque_Nm") or {}
    body += table(("arm", "max |torque| per joint [N m]"),
                  [(arm, _short(v)) for arm, v in tau.items()])
    return ("metrics", "Metrics", body + details("metrics.json", m))


def _figures_section(d: OutputDir) -> tuple[str, str, str] | None:
    figs = []
    if d.kind in ("run", "theory") and d.result is not None:
        r = d.result
        figs = [*figures.error_norms(r), figures.error_components(r), figures.tip_paths(r),
                figures.torques(r)]
    elif d.kind == "comparison" and d.rows:
        figs = [figures.comparison_bars(d.rows, "sync_rms_m", "RMS |x - x_m|", "m"),
                figures.comparison_bars(d.rows, "torque_tv_Nm_per_s",
                                        "follower torque total variation (chattering, log)",
                                        "N m/s", log=True)]
    elif d.kind == "sweep-gains" and d.rows:
        figs = [figures.gain_sweep_lines(d.rows)]
    elif d.kind == "sweep" and d.rows:
        figs = sweep_figures(d.rows)
    if not figs:
        return None
    body = "".join(f'<div class="plot">{plot(f, f"plot-{i}")}</div>' for i, f in enumerate(figs))
    return ("plots", "Interactive plots", "<p>Drag to zoom, double-click to reset, click a "
            "legend entry to hide a trace.</p>" + body)


def _frontier_section(d: OutputDir) -> tuple[str, str, str] | None:
    """The best-bandwidth table and each condition's points (``armsync compare --bandwidths``)."""
    if d.kind != "frontier" or not d.rows:
        return None
    from armsync.analysis.frontier import (
        DEFAULT_TV_FACTOR,
        best_table,
        conditions_of,
        front_table,
        groups,
        rule_text,
    )

    meta = d.extra.get("frontier") or {}
    factor = float(meta.get("tv_limit_factor", DEFAULT_TV_FACTOR))
    gs = groups(d.rows)
    best = [[c.replace("**", "") + (" (best)" if c.startswith("**") else "") for c in r]
            for r in best_table(gs, factor)]
    body = (f"<p>Medians over seeds; {esc(rule_text(factor))}. Each cell: RMS |x − x_m| [m] "
            "@ bandwidth [rad/s]. The figure (frontier.png) is under Figures.</p>"
            + table(best[0], best[1:]))
    for c in conditions_of(gs):
        rows = front_table(gs, c)
        body += f"<h3>{esc(c)}</h3>" + table(rows[0], rows[1:])
    return ("frontier", "Each source at its best (bandwidth frontiers)", body)


def _images_section(d: OutputDir) -> tuple[str, str, str] | None:
    if not d.images:
        return None
    mime = {".png": "image/png", ".gif": "image/gif"}
    body = "".join(f"<h3>{esc(p.name)}</h3>{image(p.read_bytes(), mime[p.suffix], p.name)}"
                   for p in d.images)
    return ("figures", "Figures", body)


def _rows_section(d: OutputDir) -> tuple[str, str, str] | None:
    if not d.rows:
        return None
    cols = list(d.rows[0])
    if d.kind == "sweep":
        keep = ("point", "rep", "seed", "status", "errors.sync.position.rms",
                "errors.estimate.position.rms", "errors.coordination.position.rms", "error")
        cols = [c for c in cols if c in keep or c.startswith("override.")]
    body = table(cols, [[r.get(c) for c in cols] for r in d.rows])
    for key, value in d.extra.items():
        if value is not None and key != "stability":
            body += details(f"{key}.json", value)
    return ("table", f"Results ({len(d.rows)} rows)", body)


def _stability_section(d: OutputDir) -> tuple[str, str, str] | None:
    st = d.extra.get("stability")
    if not st:
        return None
    rows: list[tuple[str, str, Any]] = []
    _flatten("", st, rows)
    return ("stability", "Stability (Theorems 1-2)", table(
        ("group", "quantity", "value"), [(a, b, _short(c)) for a, b, c in rows]))


def _versions_section(d: OutputDir) -> tuple[str, str, str]:

    made, current = d.versions, installed_versions(REPORT_PACKAGES)
    names = list(dict.fromkeys([*made, *current]))
    return ("versions", "Versions", "<p>When the directory was made (<code>versions.json"
            "</code>) and when this report was made.</p>" + table(
                ("package", "made with", "report made with"),
                [(n, made.get(n), current.get(n)) for n in names]))


def _subtitle(d: OutputDir) -> str:
    status = (d.metrics or {}).get("status")
    cls = "status-ok" if status == "ok" else "status-bad"
    parts = [f"{esc(d.kind)} directory <code>{esc(d.path)}</code>"]
    if status is not None:
        parts.append(f'status <span class="{cls}">{esc(status)}</span>')
        failure = (d.metrics or {}).get("failure")
        if failure:
            parts.append(f"stopped at t = {failure['t_s']:.4f} s ({esc(failure['arm'])}): "
                         f"{esc(failure['reason'])}")
    cmd = d.command["command"] if d.command else "not recorded (no command.json)"
    parts.append(f"made by <code>{esc(cmd)}</code>")
    stamp = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    parts.append(f"report: <code>armsync report {esc(d.path)}</code> at {stamp}")
    return "<br>".join(parts)


#: Steps :func:`build_report` reports through ``on_step`` (for a progress bar).
STEPS = 3


def build_report(directory: str | Path, on_step: Callable[[], None] | None = None) -> Path:
    """Write ``directory/report.html`` (atomically) and return its path.

    ``on_step()`` is called after each of the :data:`STEPS` steps (read, figures, write).
    """
    step = on_step or (lambda: None)
    d = load_output_dir(Path(directory))
    step()
    name = (d.scenario or {}).get("name") or (d.extra.get("sweep") or {}).get("name") \
        or d.path.name
    sections = [s for s in (_metrics_section(d), _frontier_section(d), _figures_section(d),
                            _rows_section(d),
                            _stability_section(d), _images_section(d), _scenario_section(d))
                if s is not None]
    step()
    if d.command:
        sections.append(("command", "Command", details("command.json", d.command)))
    sections.append(_versions_section(d))
    html_text = page(f"armsync {d.kind}: {name}", _subtitle(d), sections)
    path = write_text_atomic(d.path / "report.html", html_text)
    step()
    return path
