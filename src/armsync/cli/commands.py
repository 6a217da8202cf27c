"""Command line: ``armsync run``, ``armsync scenarios``.

Exit status: 0 success; 1 internal error (a bug: traceback printed); 2 invalid input
(the message names the field, no traceback); 3 the run stopped early (singular or
diverged; all outputs are still written).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from armsync.cli.parser import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_STOPPED,
    EXIT_USAGE,
    build_parser,
)
from armsync.cli.scenario import command_scenario
from armsync.cli.teleop import teleop
from armsync.config.files import builtin_text, load_scenario, scenario_names
from armsync.config.scenario import Scenario
from armsync.errors import InputError, Interrupted, Stopped
from armsync.results.result import Result


def _summary(metrics: dict[str, Any], out: Path, mode: str, files: list[str]) -> str:
    """The one-screen summary printed at the end of ``armsync run``."""
    err, (w0, w1) = metrics["errors"], metrics["window_s"]
    lines = [f"{metrics['scenario']}: {metrics['status']}, {metrics['t_end_s']:.3f} s simulated "
             f"({mode}) in {metrics['wall_time_s']:.2f} s"]
    if metrics["failure"]:
        f = metrics["failure"]
        lines.append(f"  STOPPED at t = {f['t_s']:.4f} s ({f['arm']}): {f['reason']}; the data "
                     "up to there is kept")
    groups = [g for g in ("position", "orientation") if g in err["sync"]]
    for group in groups:
        unit = "m" if group == "position" else "rad"
        lines.append(f"  {group + ' error [' + unit + ']':25s}{'peak':>11s}{'rms':>11s}"
                     f"{'at end':>11s}   (peak, rms over [{w0:g}, {w1:g}] s)")
        for name, label in (("sync", "x - x_m"), ("estimate", "x_v - x_m"),
                            ("coordination", "x - x_v")):
            vals = [err[name][group][k] for k in ("peak", "rms", "at_end")]
            lines.append(f"    {name:13s}{label:>10s}" + "".join(_fmt(v, ".3e", 11)
                                                             for v in vals))
    settle = metrics["settling_time_s"]
    lines.append("  |x - x_m| settles below " + ", ".join(
        f"{k} at {v:.2f} s" if v is not None else f"{k}: not within the run"
        for k, v in settle.items()))
    tau = metrics["max_abs_joint_torque_Nm"]
    lines.append("  max |torque| [N m]: " + "; ".join(
        f"{arm} [{', '.join('—' if v is None else f'{v:.4g}' for v in vals)}]"
        for arm, vals in tau.items()))
    if "nullspace" in metrics:  # a redundant follower (armsync.analysis.redundancy)
        ns = metrics["nullspace"]
        lines.append(f"  null space: |q - posture| peak {ns['posture_deviation_rad']['peak']:.3g}"
                     f" rad, at end {ns['posture_deviation_rad']['at_end']:.3g} rad; speed "
                     f"at end {ns['speed_rad_s']['at_end']:.3g} rad/s")
    link = (metrics.get("hardware") or {}).get("link")
    if link:  # [link]: what the network did (armsync.hardware.link.link_report)
        lines.append(f"  link: latency mean {1e3 * link['latency_mean_s']:.3g} ms, max "
                     f"{1e3 * link['latency_max_s']:.3g} ms; {link['packets_lost']} of "
                     f"{link['packets_sent']} packets lost "
                     f"({100 * link['loss_fraction']:.3g} %), {link['packets_stale']} "
                     "arrived out of order")
    for event in (metrics.get("hardware") or {}).get("events", []):  # safe mode: not plain ok
        why = event.get("reason") or (f"no leader sample for {event['duration_s']:.3g} s"
                                      if "duration_s" in event else "")
        lines.append(f"  WARNING: {event['event']} at t = {event['t_s']:.4g} s"
                     + (f": {why}" if why else ""))
    for arm, joints in metrics["torque_rating_exceeded"].items():
        for j in joints:
            lines.append(f"  WARNING: {arm} joint {j['joint']} exceeds its torque rating "
                         f"{metrics['torque_rating_Nm'][arm][j['joint'] - 1]:g} N m from "
                         f"t = {j['first_t_s']:.4g} s (peak {j['peak_over_rating']:.3g} x)")
    lines.append(f"  files in {out}/: {', '.join(files)}")
    lines.append(f"  next: armsync report {out}   |   armsync animate {out}")
    return "\n".join(lines)


def _simulate(sc: Scenario, quiet: bool) -> Result:
    """``simulate(sc)`` with a bar over simulated time (shown after 1 s unless quiet)."""
    from armsync.engines.progress import time_bar
    from armsync.engines.simulator import simulate

    with time_bar(sc.simulation.t_end, sc.name, quiet) as progress:
        return simulate(sc, progress)


def _run(args: argparse.Namespace) -> int:
    from armsync.analysis.metrics import compute_metrics
    from armsync.outputs.run_dir import save_result

    sc = command_scenario(args, args.mode, args.rate, args.follower, args.t_end)
    try:
        result = _simulate(sc, args.quiet)
    except Interrupted as stop:  # keep the run up to there, then stop as interrupted
        if isinstance(stop.result, Result) and len(stop.result.t):
            save_result(stop.result, args.out, timeseries=args.timeseries)
            print(f"armsync: stopped at t = {stop.result.t_end_s:.3f} s; the run up to there "
                  f"is in {args.out}/ (status interrupted)", file=sys.stderr)
        raise stop.cause from None
    files = [p.name for p in save_result(result, args.out, timeseries=args.timeseries).values()
             ] + ["command.json"]
    if not args.quiet or result.status != "ok":
        print(_summary(compute_metrics(result), args.out, sc.simulation.mode, files))
    return 0 if result.status == "ok" else EXIT_STOPPED


def _csv_text(rows: list[dict[str, Any]], columns: tuple[str, ...] | list[str]) -> str:
    """``rows`` as CSV text with the header ``columns`` (an empty cell for None)."""
    lines = [",".join(columns)]
    lines += [",".join("" if r[c] is None else str(r[c]) for c in columns) for r in rows]
    return "\n".join(lines) + "\n"


def _fmt(value: object, spec: str, width: int = 0) -> str:
    """``value`` formatted by ``spec``, or a dash for a missing value."""
    text = "-" if value is None else format(value, spec)
    return text.rjust(width)


def _theory(args: argparse.Namespace) -> int:
    from armsync.atomic import write_text_atomic
    from armsync.outputs.plots import lyapunov_figure, save_figure
    from armsync.outputs.run_dir import save_result
    from armsync.studies.stability import stability_report

    sc = command_scenario(args, None, None, args.follower, args.t_end)
    result = _simulate(sc, args.quiet)
    report, series = stability_report(result, delta_v=args.delta_v, delta_e=args.delta_e,
                                      ell=args.ell, V_M=args.V_M)
    save_result(result, args.out)
    write_text_atomic(args.out / "stability.json", json.dumps(report, indent=2) + "\n")
    save_figure(lyapunov_figure(series, f"{sc.name}: Lyapunov functions"),
                args.out / "lyapunov.png")
    if not args.quiet:
        lyap, emp = report["lyapunov"], report["empirical_bounds"]
        print(f"scenario {sc.name}: J_M = {report['leader_jacobian_bound_J_M']:.4f}, "
              f"V_M = {report['inputs']['V_M']:.4g} rad/s")
        for variant, d in report["designed_gains"].items():
            b = report["scenario_gains_balls"][variant]
            print(f"  {variant:9s} design: L1_m {d['L1_m']:.4g}  L2_m {d['L2_m']:.4g}  "
                  f"K_p_m {d['K_p_m']:.4g}  K_d_m {d['K_d_m']:.4g};  scenario gains' balls: "
                  f"delta_v {_fmt(b['delta_v'], '.4g')} m, delta_e {_fmt(b['delta_e'], '.4g')} m "
                  "(- : no ball)")
        print(f"  dV/dt analytic vs numerical (max rel): (14) "
              f"{_fmt(lyap['dVv_eq14_vs_numeric_max_rel'], '.2e')}, (30) "
              f"{_fmt(lyap['dVe_eq30_vs_numeric_max_rel'], '.2e')}; sup ||(e_v, z)|| "
              f"{_fmt(emp['sup_norm_ev_z'], '.4g')}, sup ||(e, s)|| "
              f"{_fmt(emp['sup_norm_e_s'], '.4g')} over {emp['window_s']} s")
        print(f"  wrote {args.out}/stability.json, lyapunov.png and the run's files")
    return 0 if result.status == "ok" else EXIT_STOPPED


def _sweep_gains(args: argparse.Namespace) -> int:
    from armsync.atomic import write_text_atomic
    from armsync.engines.progress import count_bar
    from armsync.outputs.plots import gain_sweep_figure, save_figure
    from armsync.studies.gain_sweep import (
        BOUND_WINDOW,
        COLUMNS,
        DEFAULT_KS,
        fitted_slopes,
        gain_sweep,
    )

    sc = command_scenario(args, args.mode, None, args.follower, args.t_end)
    ks = args.k or DEFAULT_KS
    with count_bar(len(ks) * len(args.rules), "sweep-gains", "run", args.quiet) as done:
        rows = gain_sweep(sc, ks, args.rules, workers=args.workers, on_done=done)
    write_text_atomic(args.out / "gain_sweep.csv", _csv_text(rows, COLUMNS))
    slopes = {col: fitted_slopes(rows, col) for col in
              ("bound_estimate_m", "bound_sync_m", "bound_estimate_velocity_mps")}
    write_text_atomic(args.out / "gain_sweep.json",
                      json.dumps({"scenario": sc.name, "fitted_log_log_slopes": slopes,
                                  "rows": rows}, indent=2) + "\n")
    save_figure(gain_sweep_figure(rows, f"{sc.name}: empirical bounds vs gain scale", slopes),
                args.out / "gain_sweep.png")
    if not args.quiet:
        print(f"sups over [{BOUND_WINDOW[0]:g}, {BOUND_WINDOW[1]:g}] s (clipped to the run), "
              "in m; L1 = L2 = k I")
        print(f"{'rule':7s}{'k':>6s}{'sup|x_v-x_m|':>14s}{'sup|x-x_m|':>12s}  status")
        for r in rows:
            est, syn = r["bound_estimate_m"], r["bound_sync_m"]
            print(f"{r['kp_kd_rule']:7s}{r['k']:6g}{_fmt(est, '.4e', 14)}"
                  f"{_fmt(syn, '.4e', 12)}  {r['status']}")
        for col, per_rule in slopes.items():
            print(f"  log-log slope of {col} against k: " + ", ".join(
                f"{rule} {_fmt(v, '.3g')}" for rule, v in per_rule.items()))
        print(f"  wrote {args.out}/gain_sweep.csv, gain_sweep.json, gain_sweep.png")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from armsync.studies.sweep import (
        builtin_sweep_path,
        builtin_sweeps,
        load_sweep,
        run_sweep,
        summary,
    )

    path = Path(args.sweep)
    if not path.is_file() and args.sweep in builtin_sweeps():
        path = builtin_sweep_path(args.sweep)
    elif not path.is_file():
        raise InputError(f"sweep {args.sweep!r} is neither a file nor a built-in sweep "
                         f"({', '.join(builtin_sweeps())}; listed by armsync scenarios)")
    sweep = load_sweep(path)
    t0 = time.perf_counter()
    table = run_sweep(sweep, args.out, workers=args.workers, scheduler=args.scheduler,
                      keep_results=args.keep_results, progress=not args.quiet)
    from armsync.analysis.robustness import ERROR
    from armsync.outputs.robustness import write_study

    if ERROR in table.column_names:  # a study over the model error (a table of hundreds)
        write_study(sweep.name, sweep.base_raw, table.to_pylist(), args.out)
    if not args.quiet:
        print(summary(table))
        print(f"  {table.num_rows} points in {time.perf_counter() - t0:.1f} s; wrote "
              f"{args.out}/results.parquet")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from armsync.analysis.metrics import WINDOW_S
    from armsync.atomic import write_text_atomic
    from armsync.config.scenario import SOURCES
    from armsync.engines.progress import count_bar, notice
    from armsync.outputs.plots import comparison_figure, save_figure
    from armsync.studies.comparison import (
        COLUMNS,
        CONDITIONS,
        compare,
        compare_jobs,
        kept_runs,
        markdown,
        medians,
        variants_of,
    )
    from armsync.studies.jobs import compile_first

    sc = command_scenario(args, None, None, None, args.t_end)
    if args.bandwidths or args.scheduler:
        from armsync.cli.frontier import frontier_command

        return frontier_command(args, sc, _csv_text)
    sources, conditions = args.sources or SOURCES, args.conditions or tuple(CONDITIONS)
    jobs = compare_jobs(sc, sources, conditions, args.seeds)
    kept = kept_runs(args.out, sc, jobs)  # the runs an interrupted compare finished
    compile_first(variants_of(sc, [j for i, j in enumerate(jobs) if i not in kept.done]),
                  notice(args.quiet))
    with count_bar(len(jobs), "compare", "run", args.quiet, initial=len(kept.done)) as done:
        rows = compare(sc, sources=sources, conditions=conditions, seeds=args.seeds,
                       workers=args.workers, on_done=done, kept=kept)
    write_text_atomic(args.out / "comparison.csv", _csv_text(rows, COLUMNS))
    md = markdown(rows)
    write_text_atomic(args.out / "comparison.md", f"# {sc.name}: median RMS sync error [m] "
                      f"over seeds, best per condition in bold\n\n{md}")
    window = (WINDOW_S[0], min(WINDOW_S[1], sc.simulation.t_end))
    fig = comparison_figure(rows, medians(rows, "sync_rms_m"), window)
    save_figure(fig, args.out / "comparison.png")
    if not args.quiet:
        print(f"median RMS |x - x_m| [m] over [{window[0]:g}, {window[1]:g}] s and the seeds "
              "(n runs each; 1 for a condition without randomness); best per condition in bold")
        print(md)
        print(f"  wrote {args.out}/comparison.csv, comparison.md, comparison.png")
    return 0


#: Subcommands whose ``--out`` directory gets a ``command.json`` (what made it).
_PRODUCERS = ("run", "teleop", "theory", "sweep-gains", "sweep", "compare")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``armsync`` console script."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    started = time.time()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)  # a clean stop, as for Ctrl-C
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, _interrupt)
        signal.signal(signal.SIGALRM, _again)
    try:
        status = _claimed_dispatch(args, argv, started)
    except InputError as exc:
        print(f"armsync: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Stopped as exc:
        print(f"armsync: stopped: {exc}", file=sys.stderr)
        return EXIT_STOPPED
    except KeyboardInterrupt as exc:
        print(f"armsync: {'terminated' if isinstance(exc, _Terminated) else 'interrupted'};"
              " the output directory keeps what was written before", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (`armsync scenarios | head`): not a bug
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception:
        import traceback

        traceback.print_exc()
        print("armsync: internal error (a bug, not your input): please report it with the "
              "traceback above", file=sys.stderr)
        return EXIT_INTERNAL
    return status


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that every ``finally`` runs."""


#: Delay before a signal that arrived inside the import machinery is raised again [s].
_RETRY_S = 0.02
_pending: list[type[KeyboardInterrupt]] = []


def _raise(exc: type[KeyboardInterrupt], frame: Any) -> None:
    """Raise ``exc`` here, unless ``frame`` is the import machinery's own code.

    An exception raised there (in a callback of an import lock) is printed as "Exception
    ignored" and lost, and the command would run on: it is raised again a moment later
    (SIGALRM), outside it.
    """
    if frame is not None and frame.f_code.co_filename.startswith("<frozen importlib"):
        _pending.append(exc)
        signal.setitimer(signal.ITIMER_REAL, _RETRY_S)
        return
    _pending.clear()
    raise exc


def _interrupt(signum: int, frame: Any) -> None:
    _raise(KeyboardInterrupt, frame)


def _terminate(signum: int, frame: Any) -> None:
    _raise(_Terminated, frame)


def _again(signum: int, frame: Any) -> None:
    if _pending:
        _raise(_pending[-1], frame)


def _claimed_dispatch(args: argparse.Namespace, argv: list[str], started: float) -> int:
    """The subcommand, on its output directory checked and locked (:mod:`armsync.cli.outdir`)."""
    if args.command not in _PRODUCERS:
        return _dispatch(args)
    from armsync.cli.outdir import RESUMABLE, claimed, record_command

    with claimed(args.out, force=args.force, resumable=RESUMABLE.get(args.command),
                 argv=argv, started=started):
        status = _dispatch(args)
        record_command(args.out, argv, started, status)
    return status


def _report(args: argparse.Namespace) -> int:
    from armsync.engines.progress import count_bar
    from armsync.report import STEPS, build_report

    with count_bar(STEPS, "report", "step", args.quiet) as done:
        path = build_report(args.dir, done)
    if not args.quiet:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, opens offline)")
    return 0


def _animate(args: argparse.Namespace) -> int:
    from armsync.engines.progress import count_bar
    from armsync.outputs.animate import animate, frame_count

    total = frame_count(args.dir, fps=args.fps, speed=args.speed, max_frames=args.max_frames)
    with count_bar(total, "animate", "frame", args.quiet) as done:
        paths = animate(args.dir, fps=args.fps, speed=args.speed, max_frames=args.max_frames,
                        mp4=not args.no_mp4, progress=lambda i, n: done())
    if not args.quiet:
        print("wrote " + ", ".join(str(p) for p in paths.values()) + f" ({total} frames)")
    return 0


def _view(args: argparse.Namespace) -> int:
    from armsync.outputs.view import write_recording

    recording = write_recording(args.dir, rate_hz=args.rate)
    if not args.quiet:
        print(recording.summary())
    return 0


def _complete_file(name: str) -> str:
    """The built-in scenario ``name`` with every field written out, ready to edit."""
    from armsync.config.files import to_toml

    first = builtin_text(name).splitlines()[0]
    head = first + "\n" if first.startswith("#") else ""
    return (f"{head}# Complete scenario file of the built-in {name!r}: every field, with the "
            f"value it uses\n# (defaults included; docs/scenarios.md describes each). Edit, "
            f"then: armsync run FILE --out DIR.\n# Or keep only what you change and add "
            f'base = "{name}" at the top to inherit the rest.\n\n'
            + to_toml(load_scenario(name)))


def _scenarios(args: argparse.Namespace) -> int:
    from armsync.studies.sweep import builtin_sweep_path, builtin_sweeps, load_sweep

    if args.show:
        sys.stdout.write(builtin_text(args.show) if args.as_written else
                         _complete_file(args.show))
        return 0
    for name in scenario_names():
        print(f"{name:24s} {load_scenario(name).description}")
    print("\nbuilt-in sweeps (armsync sweep NAME --out DIR):")
    for name in builtin_sweeps():
        path = builtin_sweep_path(name)
        about = path.read_text("utf-8").splitlines()[0].lstrip("# ").rstrip(".")
        print(f"{name:24s} {len(load_sweep(path).points)} runs: {about}")
    return 0


_HANDLERS = {"run": _run, "theory": _theory, "sweep-gains": _sweep_gains, "sweep": _sweep,
             "compare": _compare, "report": _report, "animate": _animate, "view": _view,
             "scenarios": _scenarios, "teleop": lambda args: teleop(args, _run)}


def _dispatch(args: argparse.Namespace) -> int:
    """Run the parsed subcommand; returns its exit status."""
    return _HANDLERS[args.command](args)

