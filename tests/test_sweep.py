"""Sweeps: validation, determinism across workers and Dask, resume after SIGKILL, failures."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from armsync.cli import main
from armsync.studies.sweep import (
    SweepError,
    builtin_sweep_path,
    builtin_sweeps,
    load_sweep,
    run_sweep,
)
from tests.waiting import wait_until

FAST = '''name = "fast"
base = "paper"
seed = 11
seeds = 2
[overrides]
"simulation.mode" = "sampled"
"simulation.t_end" = 1.0
[grid]
"virtual.L1" = [1.0, 3.0]
[list]
"initial.x_m" = [[0.7, 0.2], [3.0, 0.0]]
[random]
count = 2
"sensors.noise_std" = {dist = "loguniform", low = 1e-6, high = 1e-4}
'''

#: Points slow enough for a kill to land mid-sweep: the realistic loop run by the numpy
#: backend (~0.6 s a point here; the kill follows the second point's file at once).
SLOW = '''name = "slow"
base = "paper"
seed = 3
[overrides]
"simulation.mode" = "sampled"
"simulation.backend" = "numpy"
"simulation.t_end" = 2.5
"sensors.noise_std" = 1e-5
[grid]
"virtual.L1" = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5]
'''


def table(out: Path) -> list[dict[str, object]]:
    return pq.read_table(out / "results.parquet").to_pylist()


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_points_and_seeds(tmp_path: Path) -> None:
    sweep = load_sweep(write(tmp_path, FAST))
    assert len(sweep.points) == 2 * 2 * 2 * 2  # grid x list x random x seeds
    seeds = {p.seed for p in sweep.points}
    assert len(seeds) == len(sweep.points)  # every run its own stream
    assert sweep == load_sweep(write(tmp_path, FAST))  # deterministic


@pytest.mark.parametrize(("patch", "field"), [
    ('[grid]\n"virtual.L3" = [1.0]\n', "virtual.L3: unknown key"),
    ('[grid]\n"colour.red" = [1.0]\n', "grid.colour.red"),
    ('[list]\n"virtual.L1" = ["big", "small"]\n', "virtual.L1"),
    ('[random]\ncount = 2\n"virtual.L2" = {dist = "gauss"}\n', "random.virtual.L2"),
    ('speed = 3\n', "speed"),
])
def test_bad_sweeps_are_rejected_before_anything_runs(tmp_path: Path, patch: str,
                                                      field: str) -> None:
    text = 'name = "bad"\nbase = "paper"\n' + (patch if patch.startswith("speed") else patch)
    with pytest.raises(SweepError) as info:
        load_sweep(write(tmp_path, text))
    assert field in str(info.value)
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


def test_a_sweep_on_workers_compiles_its_kernels_first(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """The parent compiles the pending points' kernels before its workers start (numba's
    cache is not safe for processes compiling signatures of one function at once)."""
    import armsync.studies.sweep as sweep_module

    calls: list[list[object]] = []
    real = sweep_module.compile_first

    def recording(scenarios, write):  # type: ignore[no-untyped-def]
        assert not (tmp_path / "out" / "points").exists() or not any(
            (tmp_path / "out" / "points").glob("*.json"))  # before any point has run
        calls.append(list(scenarios))
        real(calls[-1], write)

    monkeypatch.setattr(sweep_module, "compile_first", recording)
    sweep = load_sweep(write(tmp_path, FAST))
    run_sweep(sweep, tmp_path / "out", workers=2, progress=False)
    assert len(calls) == 1
    # the 8 points with x_m = [3, 0] are out of the leader's reach: refused when built
    assert len(calls[0]) == 8 and all(sc.simulation.mode == "sampled" for sc in calls[0])
    run_sweep(sweep, tmp_path / "one", workers=1, progress=False)
    assert len(calls) == 1  # one process compiles as it goes


def test_one_and_two_workers_give_identical_tables(tmp_path: Path) -> None:
    path = write(tmp_path, FAST)
    a, b = tmp_path / "a", tmp_path / "b"
    run_sweep(load_sweep(path), a, workers=1, progress=False)
    run_sweep(load_sweep(path), b, workers=2, progress=False)
    ta, tb = table(a), table(b)
    assert ta == tb and len(ta) == 16
    statuses = [r["status"] for r in ta]
    assert statuses.count("failed") == 8 and statuses.count("ok") == 8  # x_m = [3, 0]
    failed = next(r for r in ta if r["status"] == "failed")
    assert "initial.x_m" in str(failed["error"])


def test_dask_local_cluster_gives_the_identical_table(tmp_path: Path) -> None:
    from distributed import LocalCluster

    path = write(tmp_path, FAST)
    run_sweep(load_sweep(path), tmp_path / "local", workers=1, progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        run_sweep(load_sweep(path), tmp_path / "dask", scheduler=cluster.scheduler_address,
                  progress=False)
    assert table(tmp_path / "local") == table(tmp_path / "dask")


def test_killed_sweep_resumes_without_rerunning_finished_points(tmp_path: Path) -> None:
    path = write(tmp_path, SLOW)
    ref = tmp_path / "ref"
    run_sweep(load_sweep(path), ref, workers=2, progress=False)
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "armsync.cli", "sweep", str(path), "--out",
                             str(out), "--workers", "1", "--quiet"], start_new_session=True)
    try:
        wait_until(lambda: len(list((out / "points").glob("*.json"))) >= 2,
                   "the second finished point of the sweep", proc=proc)
    finally:
        with contextlib.suppress(ProcessLookupError):  # (the sweep and its workers)
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = {f.name: f.read_bytes() for f in (out / "points").glob("*.json")}
    # the kill landed mid-sweep (4 points, about 2 s, were left when it was sent): say so
    assert 2 <= len(done) < 6, f"the kill came after {len(done)} of the 6 points"
    assert not (out / "results.parquet").exists()
    assert not list((out / "points").glob(".*.tmp"))  # atomic: no partial files left
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    for name, content in done.items():  # finished points were not rerun
        assert (out / "points" / name).read_bytes() == content
    assert table(out) == table(ref)


def test_another_sweep_into_the_same_directory_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "o"
    run_sweep(load_sweep(write(tmp_path, FAST)), out, progress=False)
    other = FAST.replace('"virtual.L1" = [1.0, 3.0]', '"virtual.L1" = [1.0, 4.0]')
    with pytest.raises(SweepError, match="another sweep"):
        run_sweep(load_sweep(write(tmp_path, other, "t.toml")), out, progress=False)


def test_builtin_sweeps_load() -> None:
    assert {"paper-initial-conditions", "paper-sensor-noise"} <= set(builtin_sweeps())
    ics = load_sweep(builtin_sweep_path("paper-initial-conditions"))
    assert len(ics.points) == 16
    noise = load_sweep(builtin_sweep_path("paper-sensor-noise"))
    assert len(noise.points) == 12
