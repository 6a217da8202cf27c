"""``armsync teleop RECORDING --leader ARM --follower ARM --out DIR``: a recording, run.

Writes ``DIR/scenario.toml`` (:mod:`armsync.config.teleop`: the arms' tables from the built-in
scenarios, a recorded leader, the default mapping by reach), then runs it exactly as
``armsync run DIR/scenario.toml --out DIR`` does: the same outputs, the same summary, so
that ``armsync report DIR`` and ``armsync animate DIR`` work on it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: ``armsync teleop`` options passed to the ``[leader.recording]`` keys of the same name.
RECORDING_OPTIONS = ("episode", "feature", "norm_mode", "topic", "time_column")


def add_parser(sub: Any, command: Callable[..., argparse.ArgumentParser],
               positive: Callable[[str], Any]) -> argparse.ArgumentParser:
    """The ``teleop`` subcommand (``command`` is :func:`armsync.cli.parser._command`)."""
    from armsync.config.teleop import ARM_PRESETS

    arms = ", ".join(ARM_PRESETS)
    p = command(sub, "teleop", "replay a recorded leader (CSV, Parquet, LeRobot, MCAP, ROS 2 "
                "bag) on a follower arm: write DIR/scenario.toml and run it", None)
    p.add_argument("recording", metavar="RECORDING", help="a CSV/Parquet file, a LeRobot "
                   "dataset folder, an MCAP file or a ROS 2 bag folder of the leader's joints")
    p.add_argument("--leader", required=True, metavar="ARM", help=f"the recorded arm: {arms}")
    p.add_argument("--follower", required=True, metavar="ARM", help=f"the follower: {arms}")
    p.add_argument("--set", action="append", default=[], metavar="TABLE.FIELD=VALUE",
                   help="override one field of the written scenario, the value in TOML (e.g. "
                   "--set leader.recording.offsets=[0,0,0,0,0,0] --set mapping.scale=1.5)")
    p.add_argument("--joints", nargs="+", metavar="NAME",
                   help="the leader's joints in its order, by the recording's names (default: "
                   "every column but the time column; LeRobot: all but the gripper)")
    p.add_argument("--units", choices=("rad", "deg"),
                   help="of the recorded positions (default rad; LeRobot: deg)")
    p.add_argument("--time-column", help="CSV/Parquet: the time stamps [s] (default t)")
    p.add_argument("--episode", type=int, help="LeRobot: the episode (default 0)")
    p.add_argument("--feature", help="LeRobot: observation.state (default) or action")
    p.add_argument("--norm-mode", choices=("degrees", "range_m100_100"),
                   help="LeRobot: how the motor positions are normalized (docs/recordings.md)")
    p.add_argument("--topic", help="MCAP/ROS 2 bag: the JointState topic (default: the only one)")
    p.add_argument("--format", choices=("csv", "parquet", "lerobot", "mcap", "rosbag"),
                   help="of RECORDING (default: from its name or folder layout)")
    p.add_argument("--t-end", type=positive, help="simulated time [s] (default: the "
                   "recording's length)")
    p.add_argument("--timeseries", choices=("csv", "parquet", "both"), default="csv",
                   help="write timeseries.csv (default), timeseries.parquet, or both")
    return p


def teleop(args: argparse.Namespace, run: Callable[[argparse.Namespace], int]) -> int:
    """Write ``args.out/scenario.toml`` for the recording and run it with ``run``.

    ``run`` is the handler of ``armsync run`` (:func:`armsync.cli.commands._run`).
    """
    import tomli_w

    from armsync.atomic import write_text_atomic
    from armsync.cli.scenario import with_sets
    from armsync.config import teleop as tp
    from armsync.config.files import from_dict
    from armsync.recording.hold import gap_events

    options = {k: getattr(args, k) for k in RECORDING_OPTIONS}
    rec_sets = [item for item in args.set  # before the recording is read (range_deg)
                if item.partition("=")[0].strip().startswith("leader.recording.")]
    keys = with_sets({"leader": {"recording": {}}}, rec_sets)["leader"]["recording"]
    recording = tp.recording_table(Path(args.recording), fmt=args.format, units=args.units,
                                   joints=args.joints, keys=keys, **options)
    lead, foll = tp.sources(args.leader, args.follower)
    raw = with_sets(tp.preset_scenario(args.leader, args.follower, recording), args.set)
    leader, follower = tp.arm_model(raw, "leader"), tp.arm_model(raw, "follower")
    tp.check_pair(raw, leader, follower, (args.leader, args.follower))
    raw = tp.complete(raw, leader, follower, tp.home(foll))
    sc = from_dict(raw)
    if tp.widen_watchdog(raw, sc):  # a 30 fps recording: the 20 ms default would trip
        sc = from_dict(raw)
    head = tp.header(lead, foll)
    if not args.quiet:
        rec, m = sc.recording, sc.workspace_map
        assert rec is not None
        print(f"teleop: {len(rec.data.t)} samples over {rec.data.duration:.3f} s from "
              f"{rec.data.source} ({rec.format}); leader {lead.describe()}, follower "
              f"{foll.describe()}; mapping scale {_numbers(m.scale)}, offset "
              f"[{', '.join(f'{v:.4g}' for v in m.offset)}] m")
        for gap in gap_events(rec.data.t, rec.data.q, sc.safety.leader_timeout_s,
                              sc.simulation.t_end):
            print(f"teleop: no leader sample for {gap['duration_s']:.6g} s after t = "
                  f"{gap['t_s']:.6g} s (a gap in the recording, longer than "
                  f"safety.leader_timeout_s = {sc.safety.leader_timeout_s:g} s): the "
                  "watchdog holds the follower in safe mode from there (docs/faults.md)")
    path = Path(args.out) / "scenario.toml"
    write_text_atomic(path, head + tomli_w.dumps(raw))
    status = run(argparse.Namespace(
        scenario=str(path), set=[], mode=None, rate=None, follower=None, t_end=args.t_end,
        quiet=args.quiet, out=args.out, timeseries=args.timeseries))
    if path.is_file():  # save_result wrote the complete file: keep it, with the comment
        write_text_atomic(path, head + path.read_text("utf-8"))
    return status


def _numbers(values: tuple[float, ...]) -> str:
    """``1.2`` for equal values (a scale), else ``-0.34, 0.26``."""
    if len(set(values)) == 1:
        return f"{values[0]:.4g}"
    return ", ".join(f"{v:.4g}" for v in values)
