"""Points per second and overhead per point of sweeps: local pool vs Dask LocalCluster.

Run: ``./dev python bench/sweep_overhead.py`` (prints a table; nothing is asserted).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from armsync.studies.sweep import load_sweep, run_sweep

SWEEP = '''name = "overhead"
base = "paper"
[overrides]
"simulation.mode" = "sampled"
"simulation.t_end" = {t_end}
[grid]
"virtual.L1" = {ks}
'''


def main() -> None:
    from distributed import LocalCluster

    ks = [1.0 + 0.05 * i for i in range(40)]
    print(f"{'points':>6s} {'t_end [s]':>9s} {'executor':24s} {'points/s':>9s} "
          f"{'s/point':>8s}")
    with tempfile.TemporaryDirectory() as tmp, LocalCluster(
            n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        for t_end in (0.001, 5.0):
            path = Path(tmp) / f"s{t_end}.toml"
            path.write_text(SWEEP.format(t_end=t_end, ks=ks))
            sweep = load_sweep(path)
            for label, kw in (("local pool, 1 process", {"workers": 1}),
                              ("local pool, 2 processes", {"workers": 2}),
                              ("Dask LocalCluster, 2 workers",
                               {"scheduler": cluster.scheduler_address})):
                out = Path(tmp) / f"{label}-{t_end}".replace(" ", "_").replace(",", "")
                t0 = time.perf_counter()
                run_sweep(sweep, out, progress=False, **kw)  # type: ignore[arg-type]
                dt = time.perf_counter() - t0
                print(f"{len(ks):6d} {t_end:9.3f} {label:24s} {len(ks) / dt:9.1f} "
                      f"{dt / len(ks):8.4f}")


if __name__ == "__main__":
    main()
