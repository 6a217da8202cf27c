"""Huge sweeps stream (issue 17): points are made on demand, a bounded window is in flight,
a killed worker is retried, and the table is written in batches."""

from __future__ import annotations

import os
import signal
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from armsync.errors import Stopped
from armsync.studies import sweep_pool
from armsync.studies.sweep import SweepError, load_sweep, point_seed
from armsync.studies.sweep_pool import pool_results
from armsync.studies.sweep_table import write_table

HEAD = 'name = "big"\nbase = "paper"\nseed = 5\n'


def _grid(n: int) -> str:
    return ", ".join(f"{1.0 + k * 1e-3:.4f}" for k in range(n))


def test_a_million_point_grid_loads_without_making_its_points(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(HEAD + f'seeds = 10\n[grid]\n"virtual.L1" = [{_grid(1000)}]\n'
                    f'"virtual.L2" = [{_grid(1000)}]\n')
    tracemalloc.start()
    sweep = load_sweep(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(sweep.points) == 10_000_000
    assert peak < 20e6  # the value lists and a few validated points, not 10^7 tables
    p = sweep.points[123_456_7]  # combination 123456 (L1 index 123, L2 index 456), rep 7
    assert (p.index, p.rep) == (123_456, 7)
    assert p.overrides == {"virtual.L1": 1.123, "virtual.L2": 1.456}
    assert p.seed == point_seed(5, 123_456, 7)
    assert sweep.points[-1].overrides == {"virtual.L1": 1.999, "virtual.L2": 1.999}


def test_the_lazy_points_are_the_old_product_in_the_old_order(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(HEAD + 'seeds = 2\n[grid]\n"virtual.L1" = [1.0, 2.0, 3.0]\n'
                    '"virtual.L2" = [4.0, 5.0]\n[list]\n"initial.x_m" = [[0.7, 0.2], [0.6, 0.3]]\n'
                    '[random]\ncount = 2\n"sensors.noise_std" = '
                    '{dist = "choice", values = [1e-5, 2e-5, 3e-5]}\n')
    sweep = load_sweep(path)
    draws = [sweep.points[k].overrides["sensors.noise_std"] for k in (0, 2)]  # the 2 draws
    expected = [{"virtual.L1": a, "virtual.L2": b, "initial.x_m": x, "sensors.noise_std": d}
                for a in (1.0, 2.0, 3.0) for b in (4.0, 5.0)
                for x in ([0.7, 0.2], [0.6, 0.3]) for d in draws]
    got = [p.overrides for p in sweep.points]
    assert got == [e for e in expected for _ in range(2)]
    assert [(p.index, p.rep) for p in sweep.points][:3] == [(0, 0), (0, 1), (1, 0)]
    assert set(draws) <= {1e-5, 2e-5, 3e-5}


def test_a_wrong_type_deep_in_a_long_grid_is_still_refused(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(HEAD + f'[grid]\n"virtual.L1" = [{_grid(900)}, "fast"]\n'
                    f'"virtual.L2" = [{_grid(900)}]\n')
    with pytest.raises(SweepError, match="point 810000-000: virtual.L1"):
        load_sweep(path)


def _double(base: int, point: int) -> dict[str, Any]:
    return {"point": point, "value": base * point}


def test_the_pool_pulls_a_window_of_points_not_all() -> None:
    pulled: list[int] = []

    def points() -> Any:
        for k in range(10_000):
            pulled.append(k)
            yield k

    results = pool_results(_double, points(), 2, 3)
    first = next(results)
    assert first["value"] == 3 * first["point"]
    assert len(pulled) <= sweep_pool.WINDOW * 2 + 2
    results.close()  # stops the workers


def _kill_once(marker: str, point: int) -> dict[str, Any]:
    if point == 3 and not os.path.exists(marker):
        Path(marker).write_text("killed")
        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would
    return {"point": point}


def _kill_always(marker: str, point: int) -> dict[str, Any]:
    if point == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    return {"point": point}


def test_a_killed_worker_is_retried_and_every_point_is_done(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows = list(pool_results(_kill_once, range(12), 2, str(tmp_path / "marker")))
    assert sorted(r["point"] for r in rows) == list(range(12))  # none lost, none twice
    assert "starting the pool again" in capsys.readouterr().err


def test_a_point_that_always_kills_its_worker_stops_the_sweep(tmp_path: Path) -> None:
    with pytest.raises(Stopped, match=f"died .* {sweep_pool.RESTARTS + 1} times"):
        list(pool_results(_kill_always, range(6), 2, str(tmp_path / "marker")))


def test_the_table_is_written_in_batches_with_one_type_a_column(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from armsync.studies import sweep_table

    monkeypatch.setattr(sweep_table, "BATCH", 7)
    rows = [{"point": k, "x": (k if k % 2 else float(k)), "tag": None if k < 20 else "a",
             "mixed": k if k < 10 else "s"} for k in range(25)]
    passes: list[int] = []

    def source() -> Any:
        passes.append(1)
        return iter(rows)

    write_table(source, tmp_path / "t.parquet")
    f = pq.ParquetFile(tmp_path / "t.parquet")
    assert len(passes) == 2 and f.metadata.num_row_groups == 4  # 7 + 7 + 7 + 4 rows
    t = f.read()
    assert str(t.schema.field("x").type) == "double"
    assert str(t.schema.field("mixed").type) == "string"
    assert t.column("tag").to_pylist() == [None] * 20 + ["a"] * 5
    np.testing.assert_array_equal(t.column("x").to_numpy(), np.arange(25.0))
    assert t.column("mixed").to_pylist()[:2] == ["0", "1"]
