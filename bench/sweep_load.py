"""Time and memory of loading a huge sweep file: a 1000 x 1000 grid x 10 seeds (10^7 points).

    ./dev python bench/sweep_load.py [N]      # an N x N grid (default 1000)

Prints one table row: points, load_sweep seconds, peak RSS (MiB) of this process.
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time
from pathlib import Path

from armsync.studies.sweep import load_sweep

n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
values = ", ".join(f"{1.0 + k * 1e-3:.4f}" for k in range(n))
with tempfile.TemporaryDirectory() as tmp:
    path = Path(tmp) / "big.toml"
    path.write_text(f'name = "big"\nbase = "paper"\nseed = 5\nseeds = 10\n[overrides]\n'
                    f'"simulation.mode" = "sampled"\n[grid]\n"virtual.L1" = [{values}]\n'
                    f'"virtual.L2" = [{values}]\n')
    t0 = time.perf_counter()
    sweep = load_sweep(path)
    wall = time.perf_counter() - t0
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print("| grid | points | load_sweep [s] | peak RSS [MiB] |\n|---|---|---|---|")
print(f"| {n} x {n} x 10 seeds | {len(sweep.points):,} | {wall:.2f} | {rss:.0f} |")
