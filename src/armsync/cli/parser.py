"""The command line's parser: subcommands, their options, help texts and examples."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from armsync.config.scenario import FOLLOWER_LAWS

EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_STOPPED = 3
EXIT_INTERRUPTED = 130  # after Ctrl-C: 128 + SIGINT, as shells report it

EXAMPLES = """examples:
  armsync run paper --out out/paper                 # the paper's Sect. 6 experiment
  armsync run paper --mode sampled --out out/paper-1khz
  armsync run ur5-to-ur10 --mode sampled --t-end 5 --out out/ur   # a quick look
  armsync run my_scenario.toml --out out/mine
  armsync run paper-torque-drive --follower virtual-ff --out out/ff
  armsync teleop leader.csv --leader ur5 --follower ur10 --out out/tele  # a recording
  armsync teleop z1-dataset/ --episode 3 --leader z1 --follower ur5 --out out/t3  # LeRobot
  armsync theory paper --out out/theory             # gain design, Lyapunov checks
  armsync sweep-gains paper --out out/sweep         # L1 = L2 = k I, k = 0.5 ... 20
  armsync sweep paper-initial-conditions --out out/ics   # a built-in sweep, all cores
  armsync sweep my_sweep.toml --out out/s --scheduler tcp://host:8786   # on Dask
  armsync compare paper --out out/compare          # velocity sources x sensing conditions
  armsync compare paper --conditions ideal --seeds 1 --t-end 10 --out out/cmp  # small
  armsync compare paper --bandwidths 0.3 1 3 10 30 100 --seeds 2 --out out/frontier
  armsync report out/paper                          # out/paper/report.html, one offline page
  armsync report out/compare                        # works on every command's directory
  armsync animate out/paper                         # out/paper/animation.gif (+ .mp4)
  armsync animate out/ur --speed 1 --no-mp4         # 6-DOF: a 3-D view, real time
  armsync view out/paper                            # out/paper/recording.rrd: rerun FILE
  armsync view out/ur --rate 100                    # URDF meshes, poses at 100 Hz
  armsync scenarios                                 # list the built-in scenarios
  armsync scenarios --show paper > my_scenario.toml # a complete file to start from
"""


EXIT_STATUS = """exit status: 0 ok; 1 internal error (a bug: traceback printed); 2 invalid input
(the message names the field); 3 the run stopped early (singular or diverged; outputs kept);
130 interrupted (Ctrl-C or SIGTERM; a run keeps its data up to there)
"""


def _examples(name: str) -> str:
    """The lines of :data:`EXAMPLES` for subcommand ``name``."""
    lines = [ln for ln in EXAMPLES.splitlines()[1:] if ln.split()[1:2] == [name]]
    return "examples:\n" + "\n".join(lines) + "\n\nall commands: armsync --help\n"


def _command(sub: argparse._SubParsersAction, name: str, help_text: str,
             target: tuple[str, str] | None = ("scenario", "built-in scenario name or path to "
                                                "a TOML scenario file"),
             out_help: str = "output directory", quiet_help: str = "print nothing on success",
             ) -> argparse.ArgumentParser:
    """A subcommand with the common positional, ``--out`` and ``--quiet`` arguments."""
    p = sub.add_parser(name, help=help_text, epilog=_examples(name),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    if target is not None:
        p.add_argument(target[0], help=target[1])
        if target[0] == "scenario":
            p.add_argument("--set", action="append", default=[], metavar="TABLE.FIELD=VALUE",
                           help="override one scenario field, the value in TOML "
                                "(e.g. --set virtual.L1=2.0 --set follower.drive='\"torque\"')")
    p.add_argument("--out", required=True, type=Path, help=out_help)
    p.add_argument("--force", action="store_true",
                   help="replace the outputs of an earlier command in --out as a whole")
    p.add_argument("--quiet", action="store_true", help=quiet_help)
    return p


def _on_dir(sub: argparse._SubParsersAction, name: str, help_text: str,
            dir_help: str = "an output directory of another armsync command"
            ) -> argparse.ArgumentParser:
    """A subcommand that works on an existing output directory ``dir``."""
    p = sub.add_parser(name, help=help_text, epilog=_examples(name),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", type=Path, help=dir_help)
    return p


def _number(kind: type, low: float, strict: bool) -> Any:
    """An argparse type: a finite ``kind`` above ``low`` (or at least it)."""
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value) or value < low or (strict and value == low):
            bound = f"> {low:g}" if strict else f">= {low:g}"
            raise argparse.ArgumentTypeError(f"must be a finite number {bound}, got {text}")
        return value
    return parse


POSITIVE, AT_LEAST_ONE = _number(float, 0.0, True), _number(float, 1.0, False)
COUNT = _number(int, 1, False)


def build_parser() -> argparse.ArgumentParser:
    """The parser of every ``armsync`` subcommand, with their help texts and examples."""
    p = argparse.ArgumentParser(
        prog="armsync", description="Operational-space leader-follower synchronization of "
        "robot arms through a virtual velocity estimate (Kyrkjebø & Pettersen).",
        epilog=EXAMPLES + "\n" + EXIT_STATUS,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    from armsync._version import __version__

    p.add_argument("--version", action="version", version=f"armsync {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    run = _command(sub, "run", "simulate a scenario and write figure, time series, metrics")
    run.add_argument("--mode", choices=("continuous", "sampled"),
                     help="override simulation.mode")
    run.add_argument("--rate", type=POSITIVE, help="override simulation.sample_rate_hz [Hz]")
    run.add_argument("--t-end", type=POSITIVE, help="override simulation.t_end [s]")
    run.add_argument("--follower", choices=FOLLOWER_LAWS,
                     help="override follower_control.law: the paper's (28), or (28) plus the "
                     "feed-forward M L1 dx_v (virtual-ff) or M L1 dx_m (oracle-ff, diagnosis)")
    run.add_argument("--timeseries", choices=("csv", "parquet", "both"), default="csv",
                     help="write timeseries.csv (default), timeseries.parquet, or both")
    from armsync.cli.teleop import add_parser

    add_parser(sub, _command, POSITIVE)
    th = _command(sub, "theory", "gain design from Theorems 1-2, Lyapunov functions along a run")
    th.add_argument("--delta-v", type=POSITIVE, default=0.01,
                    help="ball radius for (16)-(17) [m]")
    th.add_argument("--delta-e", type=POSITIVE, default=0.01, help="ball radius for (31)")
    th.add_argument("--ell", type=AT_LEAST_ONE, default=1.0, help="gain eigenvalue spread, >= 1")
    th.add_argument("--V-M", dest="V_M", type=POSITIVE,
                    help="leader joint-speed bound (7) [rad/s]; default: the run's sup ||dq_m||")
    th.add_argument("--follower", choices=FOLLOWER_LAWS, help="override follower_control.law")
    th.add_argument("--t-end", type=POSITIVE, help="override simulation.t_end [s]")
    sw = _command(sub, "sweep-gains", "scale L1 = L2 = k I and report the empirical bounds")
    sw.add_argument("--k", type=POSITIVE, nargs="+", help="gain scales (default 0.5 1 2 5 10 20)")
    sw.add_argument("--rules", nargs="+", choices=("fixed", "design"),
                    default=["fixed", "design"], help="K_p, K_d rules to sweep")
    sw.add_argument("--workers", type=COUNT, default=os.cpu_count() or 1,
                    help="parallel processes (default: all cores)")
    sw.add_argument("--follower", choices=FOLLOWER_LAWS, help="override follower_control.law")
    sw.add_argument("--mode", choices=("continuous", "sampled"),
                    help="override simulation.mode")
    sw.add_argument("--t-end", type=POSITIVE, help="override simulation.t_end [s]")
    swp = _command(sub, "sweep", "run a sweep file (grid/list/random overrides x seeds), "
                   "resumable", ("sweep", "sweep file, or a built-in sweep name"),
                   "output directory (resumable)", "no progress bar or summary")
    swp.add_argument("--workers", type=COUNT, default=os.cpu_count() or 1,
                     help="local processes (default: all cores)")
    swp.add_argument("--scheduler", metavar="ADDRESS",
                     help="run on the Dask distributed scheduler at ADDRESS instead")
    swp.add_argument("--keep-results", action="store_true",
                     help="also keep every point's run files in OUT/runs/")
    cmp_ = _command(sub, "compare", "every leader-velocity source under sensing conditions, "
                    "several seeds")
    cmp_.add_argument("--seeds", type=COUNT, default=3, help="seeds per condition (default 3)")
    cmp_.add_argument("--conditions", nargs="+", help="subset of the sensing conditions")
    cmp_.add_argument("--sources", nargs="+", help="subset of the velocity sources")
    cmp_.add_argument("--t-end", type=POSITIVE, help="override simulation.t_end [s]")
    cmp_.add_argument("--workers", type=COUNT, default=os.cpu_count() or 1)
    cmp_.add_argument("--bandwidths", type=POSITIVE, nargs="+", metavar="B",
                      help="run each source at each bandwidth B [rad/s] and write the "
                      "frontiers (frontier.csv, .md, .png; docs/comparison.md)")
    cmp_.add_argument("--tv-limit", type=POSITIVE, default=3.0, metavar="K",
                      help="with --bandwidths: a source's best bandwidth keeps its torque "
                      "total variation within K x the oracle's (default 3)")
    cmp_.add_argument("--scheduler", metavar="ADDRESS",
                      help="with --bandwidths: run on the Dask scheduler at ADDRESS")
    rep = _on_dir(sub, "report", "one self-contained HTML page (DIR/report.html) of any "
                  "output directory: run, theory, compare, sweep-gains, sweep")
    rep.add_argument("--quiet", action="store_true", help="print nothing on success")
    ani = _on_dir(sub, "animate", "DIR/animation.gif (and .mp4 where ffmpeg is available) "
                  "of leader, virtual ghost and follower of a run", "a run directory (of "
                  "armsync run or armsync theory)")
    ani.add_argument("--fps", type=POSITIVE, default=25.0, help="frames per second (default 25)")
    ani.add_argument("--speed", type=POSITIVE, default=2.0,
                     help="simulated seconds per second of video (default 2)")
    ani.add_argument("--max-frames", type=COUNT, help="cap on the number of frames")
    ani.add_argument("--no-mp4", action="store_true", help="write the GIF only")
    ani.add_argument("--quiet", action="store_true", help="no progress bar, print nothing")
    vw = _on_dir(sub, "view", "DIR/recording.rrd for the rerun viewer: the arms in 3-D (URDF "
                 "meshes), errors and torques, on a time line to scrub", "a run directory")
    vw.add_argument("--rate", type=POSITIVE, default=50.0,
                    help="poses of the arms per simulated second (default 50; the plots "
                    "keep every sample)")
    vw.add_argument("--quiet", action="store_true", help="print nothing on success")
    sc = sub.add_parser("scenarios", help="list the built-in scenarios or print one",
                        epilog=_examples("scenarios"),
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sc.add_argument("--show", metavar="NAME", help="print a complete scenario file of NAME: "
                    "every field with its value (schema: docs/scenarios.md)")
    sc.add_argument("--as-written", action="store_true",
                    help="with --show: the built-in file as written, with its comments")
    return p


#: Scenario fields that command-line options override, for naming them in errors.
