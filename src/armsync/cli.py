"""Command line: ``armsync run``, ``armsync scenarios``.

Exit status: 0 success; 2 invalid input (the message names the field, no traceback);
3 the run stopped early (singular or diverged; all outputs are still written).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from armsync.config import FOLLOWER_LAWS, Scenario
from armsync.scenario import ScenarioError, builtin_text, load_scenario, scenario_names

EXIT_USAGE = 2
EXIT_STOPPED = 3

EXAMPLES = """examples:
  armsync run paper --out out/paper                 # the paper's Sect. 6 experiment
  armsync run paper --mode sampled --out out/paper-1khz
  armsync run my_scenario.toml --out out/mine
  armsync scenarios                                 # list the built-in scenarios
  armsync scenarios --show paper > my_scenario.toml # a complete file to start from
"""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="armsync", description="Operational-space leader-follower synchronization of "
        "robot arms through a virtual velocity estimate (Kyrkjebø & Pettersen).",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a scenario and write figure, time series, metrics",
                         epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("scenario", help="built-in scenario name or path to a TOML scenario file")
    run.add_argument("--out", required=True, type=Path, help="output directory")
    run.add_argument("--mode", choices=("continuous", "sampled"),
                     help="override simulation.mode")
    run.add_argument("--rate", type=float, help="override simulation.sample_rate_hz [Hz]")
    run.add_argument("--follower", choices=FOLLOWER_LAWS,
                     help="override follower_control.law: the paper's (28), or (28) plus the "
                     "feed-forward M L1 dx_v (virtual-ff) or M L1 dx_m (oracle-ff, diagnosis)")
    run.add_argument("--quiet", action="store_true", help="print nothing on success")
    sc = sub.add_parser("scenarios", help="list the built-in scenarios or print one",
                        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    sc.add_argument("--show", metavar="NAME", help="print the complete scenario file of NAME")
    return p


def _with_overrides(sc: Scenario, mode: str | None, rate: float | None,
                    law: str | None = None) -> Scenario:
    if law is not None:
        sc = dataclasses.replace(sc, follower_control=dataclasses.replace(
            sc.follower_control, law=law))  # type: ignore[arg-type]
    sim = sc.simulation
    if mode is not None:
        sim = dataclasses.replace(sim, mode=mode)  # type: ignore[arg-type]
    if rate is not None:
        sim = dataclasses.replace(sim, sample_rate_hz=rate)
    return dataclasses.replace(sc, simulation=sim)


def _summary(metrics: dict[str, object], out: Path) -> str:
    err = metrics["errors"]
    assert isinstance(err, dict)
    lines = [f"scenario {metrics['scenario']}: status {metrics['status']}, "
             f"t_end {metrics['t_end_s']:.3f} s, wall {metrics['wall_time_s']:.2f} s"]
    if metrics["failure"]:
        lines.append(f"  stopped: {metrics['failure']}")
    lines.append("  error (window 5-25 s)      peak [m]     rms [m]   at 25 s [m]")
    rows = (("sync", "x - x_m"), ("estimate", "x_v - x_m"), ("coordination", "x - x_v"))
    for name, label in rows:
        pos = err[name]["position"]
        vals = [pos[k] for k in ("peak", "rms", "at_25")]
        cells = "".join(f"{v:12.3e}" if v is not None else f"{'-':>12}" for v in vals)
        lines.append(f"  {name:13s}{label:>11s}  {cells}")
    lines.append(f"  settling |x - x_m|: {metrics['settling_time_s']}")
    lines.append(f"  wrote {out}/figure2.png, timeseries.csv, metrics.json, scenario.toml")
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    from armsync.simulator import simulate

    sc = _with_overrides(load_scenario(args.scenario), args.mode, args.rate, args.follower)
    result = simulate(sc)
    result.save(args.out)
    if not args.quiet or result.status != "ok":
        print(_summary(result.metrics(), args.out))
    return 0 if result.status == "ok" else EXIT_STOPPED


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``armsync`` console script."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "run":
            return _run(args)
        if args.show:
            sys.stdout.write(builtin_text(args.show))
        else:
            for name in scenario_names():
                print(f"{name:24s} {load_scenario(name).description}")
        return 0
    except (ScenarioError, ValueError) as exc:
        print(f"armsync: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
