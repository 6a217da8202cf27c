"""``armsync compare SCENARIO --bandwidths B1 B2 ... --out DIR``: bandwidth frontiers.

Writes ``DIR/frontier.csv`` (one row per source x bandwidth x condition x seed),
``DIR/frontier.md`` (the best-bandwidth table and each condition's points and Pareto
front), ``DIR/frontier.png`` and ``DIR/frontier.json`` (the rule and its inputs, which
``armsync report DIR`` reads). Each finished run is kept in ``DIR/runs/``: the same
command on the same ``DIR`` resumes (:func:`armsync.studies.comparison.kept_runs`).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import Any

from armsync.config.scenario import SOURCES, Scenario
from armsync.errors import InputError


def frontier_command(args: argparse.Namespace, sc: Scenario,
                     csv_text: Callable[[list[dict[str, Any]], tuple[str, ...]], str]) -> int:
    """Run the frontier of ``sc`` for the parsed ``compare`` options; returns exit status 0.

    ``csv_text(rows, columns)`` writes the table (the CLI's, passed in: no import circle).
    """
    from armsync.analysis.frontier import (
        best_bandwidths,
        best_table,
        groups,
        mark_fronts,
        markdown,
        rule_text,
        tv_limits,
    )
    from armsync.analysis.metrics import WINDOW_S
    from armsync.atomic import write_text_atomic
    from armsync.engines.progress import count_bar, notice
    from armsync.outputs.plots import frontier_figure, save_figure
    from armsync.studies.comparison import (
        CONDITIONS,
        FRONTIER_COLUMNS,
        check_window,
        frontier_jobs,
        kept_runs,
        run_frontier,
        variants_of,
    )
    from armsync.studies.jobs import compile_first

    if not args.bandwidths:
        raise InputError("--scheduler: runs the frontier of --bandwidths; give the bandwidths "
                         "too (e.g. --bandwidths 1 10)")
    sources, conditions = args.sources or SOURCES, args.conditions or tuple(CONDITIONS)
    jobs = frontier_jobs(sources, args.bandwidths, conditions, args.seeds)
    check_window(sc)
    kept = kept_runs(args.out, sc, jobs)  # the runs an interrupted frontier finished
    if args.scheduler is None:  # Dask workers compile on their own machines
        compile_first(variants_of(sc, [j for i, j in enumerate(jobs) if i not in kept.done]),
                      notice(args.quiet))
    with count_bar(len(jobs), "compare", "run", args.quiet, initial=len(kept.done)) as done:
        rows = run_frontier(sc, jobs, workers=args.workers, scheduler=args.scheduler,
                            on_done=done, kept=kept)
    factor = args.tv_limit
    write_text_atomic(args.out / "frontier.csv", csv_text(rows, FRONTIER_COLUMNS))
    write_text_atomic(args.out / "frontier.md", markdown(
        rows, factor, f"{sc.name}: bandwidth frontiers"))
    window = (WINDOW_S[0], min(WINDOW_S[1], sc.simulation.t_end))
    gs = mark_fronts(groups(rows))
    limits = tv_limits(gs, factor)
    write_text_atomic(args.out / "frontier.json", json.dumps({
        "scenario": sc.name, "bandwidths_rad_s": list(args.bandwidths),
        "conditions": list(conditions), "seeds": args.seeds, "window_s": list(window),
        "tv_limit_factor": factor, "rule": rule_text(factor),
        "tv_limits_Nm_per_s": limits}, indent=2) + "\n")
    save_figure(frontier_figure(gs, limits, best_bandwidths(gs, factor)),
                args.out / "frontier.png")
    if not args.quiet:
        print(f"{len(rows)} runs; median RMS |x - x_m| [m] over [{window[0]:g}, {window[1]:g}] "
              f"s @ best bandwidth [rad/s]; {rule_text(factor)}")
        table = best_table(gs, factor)
        print("| " + " | ".join(table[0]) + " |\n" + "|---" * len(table[0]) + "|")
        for r in table[1:]:
            print("| " + " | ".join(r) + " |")
        print(f"\n  wrote {args.out}/frontier.csv, frontier.md, frontier.png, frontier.json")
    return 0
