"""Write src/armsync/scenarios/data/paper-leader.csv: the paper's leader, recorded.

The leader's joint positions q_m of ``armsync run paper --mode sampled`` at every
controller sample (1 kHz, t = 0 .. 30 s), as the built-in scenario ``paper-recorded``
replays them. Run from the repository root::

    .venv/bin/python bench/make_paper_recording.py
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np

from armsync.atomic import write_text_atomic
from armsync.config.files import load_scenario
from armsync.engines.simulator import simulate

OUT = Path(__file__).resolve().parents[1] / "src" / "armsync" / "scenarios" / "data"


def main() -> None:
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, mode="sampled"))
    res = simulate(sc)
    q_m = res["q_m"]
    buf = io.StringIO()
    buf.write("# The leader of `armsync run paper --mode sampled`: its joint positions q_m\n"
              "# [rad] at every controller sample (1 kHz, 0-30 s), written by\n"
              "# bench/make_paper_recording.py (armsync.simulate of the built-in scenario\n"
              "# 'paper' with simulation.mode = 'sampled'). Replayed by 'paper-recorded'.\n")
    np.savetxt(buf, np.column_stack([res.t, q_m]), fmt=("%.3f", "%.12g", "%.12g"),
               delimiter=",", header="t,q1,q2", comments="")
    OUT.mkdir(parents=True, exist_ok=True)
    write_text_atomic(OUT / "paper-leader.csv", buf.getvalue())
    print(f"wrote {OUT / 'paper-leader.csv'}: {len(res.t)} samples")


if __name__ == "__main__":
    main()
