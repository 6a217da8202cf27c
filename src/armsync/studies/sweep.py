"""Sweeps: many scenarios from one base, run on a process pool or a Dask cluster, resumable.

A sweep file (TOML)::

    name = "my-sweep"
    base = "paper"                 # scenario name, or a path relative to the sweep file
    seed = 2026                    # sweep seed: every random stream derives from it
    seeds = 3                      # repetitions of every point, each with its own seed
    [overrides]                    # applied to every point
    "simulation.mode" = "sampled"
    [grid]                         # cartesian product of the listed values
    "virtual.L1" = [1.0, 2.0, 5.0]
    [list]                         # zipped lists, all the same length
    "initial.x_m" = [[0.7, 0.2], [0.6, 0.3]]
    [random]                       # `count` draws per field from a stated distribution
    count = 8
    "sensors.noise_std" = {dist = "loguniform", low = 1e-5, high = 1e-3}

Every key names a scenario field as ``table.field``; unknown fields and values of the
wrong type are rejected before anything runs (each point's scenario is built and
validated first; a point whose *value* is invalid for the scenario is recorded as
failed). Point ``(i, rep)`` gets ``sensors.seed`` from
``numpy.random.SeedSequence(seed, spawn_key=(i, rep))``, so the table does not depend
on the number of workers or on the scheduler. Each outcome is written atomically to
``DIR/points/`` as it finishes; a restarted sweep runs only the points not yet done.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
import sys
import time
import tomllib
import traceback
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, overload

import numpy as np

from armsync.analysis.metrics import compute_metrics
from armsync.atomic import register, write_text_atomic
from armsync.config.files import ScenarioError, from_dict, resolve
from armsync.engines.progress import count_bar
from armsync.engines.simulator import simulate
from armsync.outputs.run_dir import save_result
from armsync.results.versions import installed_versions
from armsync.studies.jobs import compile_first
from armsync.studies.sweep_pool import pool_results
from armsync.studies.sweep_spec import (
    Combinations,
    SweepError,
    check_key,
    combinations,
    set_key,
    table,
)
from armsync.studies.sweep_table import summary, table_rows, write_table
from armsync.sweeps import builtin_sweep_path, builtin_sweeps

__all__ = ["Sweep", "SweepError", "builtin_sweep_path", "builtin_sweeps", "load_sweep",
           "run_sweep", "summary"]

_SWEEP_KEYS = {"name", "description", "base", "seed", "seeds", "overrides", "grid", "list",
               "random"}


@dataclasses.dataclass(frozen=True)
class Point:
    """One run of a sweep: its index, repetition, overrides and derived seed."""

    index: int
    rep: int
    overrides: dict[str, Any]
    seed: int

    @property
    def key(self) -> str:
        """File-name key of this point."""
        return f"{self.index:05d}-{self.rep:03d}"


def point_seed(seed: int, index: int, rep: int) -> int:
    """``sensors.seed`` of point ``(index, rep)`` of a sweep with seed ``seed``."""
    return int(np.random.SeedSequence(seed, spawn_key=(index, rep)).generate_state(1)[0])


class Points(Sequence[Point]):
    """The points of a sweep, each made when it is asked for: combinations x repetitions."""

    def __init__(self, combos: Combinations, seeds: int, seed: int) -> None:
        self.combos, self.seeds, self.seed = combos, seeds, seed

    def __len__(self) -> int:
        return len(self.combos) * self.seeds

    @overload
    def __getitem__(self, k: int) -> Point: ...
    @overload
    def __getitem__(self, k: slice) -> list[Point]: ...

    def __getitem__(self, k: int | slice) -> Point | list[Point]:
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        if not -len(self) <= k < len(self):
            raise IndexError(k)
        i, rep = divmod(k % len(self), self.seeds)
        return Point(i, rep, self.combos[i], point_seed(self.seed, i, rep))

    def of(self, index: int, rep: int) -> Point | None:
        """Point ``(index, rep)``, or None if this sweep has no such point."""
        if 0 <= index < len(self.combos) and 0 <= rep < self.seeds:
            return self[index * self.seeds + rep]
        return None


@dataclasses.dataclass(frozen=True, eq=False)
class Sweep:
    """A parsed, validated sweep: the base scenario table and its points (made lazily)."""

    name: str
    base_raw: dict[str, Any]
    points: Points
    digest: str

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Sweep) and (self.name, self.digest) == (other.name,
                                                                        other.digest)

    __hash__ = None  # type: ignore[assignment]


def load_sweep(path: str | Path) -> Sweep:
    """Parse and validate a sweep file.

    The points are not built here (a sweep may have millions): one point per (field,
    value type) is built and validated, which catches every unknown field and wrong type.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text("utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SweepError(f"{path}: {exc}") from None
    unknown = set(doc) - _SWEEP_KEYS
    if unknown:
        raise SweepError(f"{sorted(unknown)[0]}: unknown key; expected one of "
                         f"{', '.join(sorted(_SWEEP_KEYS))}")
    seed, seeds = doc.get("seed", 0), doc.get("seeds", 1)
    for key, value in (("seed", seed), ("seeds", seeds)):
        if isinstance(value, bool) or not isinstance(value, int) or value < (1 if key == "seeds"
                                                                             else 0):
            raise SweepError(f"{key}: expected an integer >= {1 if key == 'seeds' else 0}")
    base = doc.get("base")
    if not isinstance(base, str):
        raise SweepError("base: expected the name or path of a scenario")
    base_ref = base if not base.endswith(".toml") else str((path.parent / base).resolve())
    try:
        base_raw = resolve(base_ref)
    except ScenarioError as exc:
        raise SweepError(f"base: {exc}") from None
    for key, value in table(doc, "overrides").items():
        check_key(key, "overrides")
        set_key(base_raw, key, value)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**31 - 1,)))
    combos = combinations(doc, rng)
    _validate_base(base_raw, {*combos.grid, *combos.lists, *combos.draws})
    points = Points(combos, seeds, seed)
    for i in combos.representatives():  # repetitions differ only in their seed
        _validate_types(base_raw, points[i * seeds])
    spec = [base_raw, seed, seeds, *(table(doc, k) for k in ("grid", "list", "random"))]
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()
                            ).hexdigest()[:16]
    return Sweep(str(doc.get("name", path.stem)), base_raw, points, digest)


def point_raw(base_raw: dict[str, Any], point: Point) -> dict[str, Any]:
    """The scenario table of one point: the base, its overrides and its sensor seed."""
    raw = json.loads(json.dumps(base_raw))
    for key, value in point.overrides.items():
        set_key(raw, key, value)
    set_key(raw, "sensors.seed", point.seed)
    raw["name"] = f"{raw.get('name', 'sweep')}-{point.key}"
    return raw


def _validate_base(base_raw: dict[str, Any], varied: set[str]) -> None:
    """The base with the overrides must be a valid scenario, but for the varied fields.

    An error outside the fields the points vary is the sweep file's, not one point's.
    """
    try:
        from_dict(json.loads(json.dumps(base_raw)))
    except ScenarioError as exc:
        field = str(exc).split(":", 1)[0]
        if not any(field.startswith(k) or k.startswith(field) for k in varied):
            raise SweepError(f"overrides (or base): {exc}") from None


def _validate_types(base_raw: dict[str, Any], point: Point) -> None:
    """Reject unknown fields and wrong types now; invalid values fail at run time."""
    try:
        from_dict(point_raw(base_raw, point))
    except ScenarioError as exc:
        msg = str(exc)
        field = msg.split(":", 1)[0]
        if "unknown key" in msg or "expected" in msg and any(
                k.startswith(field) for k in point.overrides):
            raise SweepError(f"point {point.key}: {msg}") from None


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    elif isinstance(value, list):
        out[prefix] = json.dumps(value)
    else:
        out[prefix] = value


def run_point(base_raw: dict[str, Any], point: Point, keep_dir: str | None = None
              ) -> dict[str, Any]:
    """Run one point; never raises: a failure is recorded with its error text."""
    start = time.perf_counter()
    row: dict[str, Any] = {"point": point.index, "rep": point.rep, "seed": point.seed}
    for key, value in point.overrides.items():
        row[f"override.{key}"] = json.dumps(value)
    try:
        result = simulate(from_dict(point_raw(base_raw, point)))
        metrics = compute_metrics(result)
        metrics.pop("wall_time_s", None)
        metrics.pop("scenario", None)
        flat: dict[str, Any] = {}
        _flatten("", metrics, flat)
        row.update(flat)
        row["error"] = None
        if keep_dir is not None:
            save_result(result, Path(keep_dir) / point.key)
    except Exception as exc:  # recorded, the sweep goes on
        row["status"] = "failed"
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc(limit=3)
    row["wall_time_s"] = time.perf_counter() - start
    return row


def _read_point(path: Path, point: Point) -> dict[str, Any] | None:
    """The outcome in ``path`` if it is readable and is ``point``'s, else ``None``."""
    try:
        row = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError):
        return None
    ok = isinstance(row, dict) and (row.get("point"), row.get("rep")) == (point.index, point.rep)
    return row if ok else None


def _pending(sweep: Sweep, out: Path) -> tuple[int, Iterator[Point]]:
    """How many points have no readable outcome, and those points, made one at a time.

    A corrupt outcome is removed and run again; a file of no point of this sweep is left
    alone and is not a row of the table.
    """
    done: set[tuple[int, int]] = set()
    with os.scandir(out / "points") as entries:
        for entry in entries:
            index, _, rep = entry.name.removesuffix(".json").partition("-")
            p = (sweep.points.of(int(index), int(rep)) if index.isdigit() and rep.isdigit()
                 else None)
            if p is None or entry.name != f"{p.key}.json":
                continue
            if _read_point(Path(entry.path), p) is None:
                Path(entry.path).unlink()
            else:
                done.add((p.index, p.rep))
    seeds = sweep.points.seeds
    todo = (sweep.points[k] for k in range(len(sweep.points)) if divmod(k, seeds) not in done)
    return len(sweep.points) - len(done), todo


#: Pending points whose kernels are compiled before the workers start (a sweep of millions
#: of points is not built whole to find its kinds).
COMPILE_FIRST_POINTS = 256


def _scenarios(base_raw: dict[str, Any], points: Sequence[Point]) -> Iterator[Any]:
    """The scenarios of ``points`` that build (an invalid one fails in its run, recorded).

    Those of the first :data:`COMPILE_FIRST_POINTS` pending points are compiled before
    the workers start (:func:`~armsync.studies.jobs.compile_first`; a kind that appears
    only later compiles in its worker, as without this): numba's
    on-disk cache is not safe for processes that compile different signatures of one
    function at once (a sweep over arms of different sizes), and workers that compile the
    same kernels at once only repeat each other's work.
    """
    for p in points:
        try:
            yield from_dict(point_raw(base_raw, p))
        except (ScenarioError, ValueError):
            continue


def _iter_results(sweep: Sweep, todo: Iterable[Point], workers: int, scheduler: str | None,
                  keep: str | None) -> Iterator[dict[str, Any]]:
    if scheduler:
        from armsync.studies.sweep_dask import dask_results

        yield from dask_results(scheduler, run_point, todo, sweep.base_raw, keep)
    elif workers <= 1:
        for p in todo:
            yield run_point(sweep.base_raw, p, keep)
    else:

        yield from pool_results(run_point, todo, workers, sweep.base_raw, keep)


def run_sweep(sweep: Sweep, out: Path, *, workers: int = 1, scheduler: str | None = None,
              keep_results: bool = False, progress: bool = True) -> Any:
    """Run the points not yet done in ``out``, then write ``out/results.parquet``.

    Returns the table (a ``pyarrow.Table``, sorted by point and repetition; its
    ``to_pylist()`` gives the rows).
    """
    import pyarrow.parquet as pq

    out.mkdir(parents=True, exist_ok=True)
    register(out / "points")  # listed in out's manifest (armsync.atomic), as runs/ below
    (out / "points").mkdir(exist_ok=True)
    meta = out / "sweep.json"
    for debris in (out / "points").glob(".*.tmp"):  # a write cut short by a kill
        debris.unlink(missing_ok=True)
    if meta.exists():
        try:
            old = json.loads(meta.read_text("utf-8"))
            assert isinstance(old, dict)
        except (ValueError, AssertionError):
            raise SweepError(f"--out: {meta} is not a readable sweep record; use --force to "
                             "start the sweep again") from None
        if old.get("digest") != sweep.digest:
            raise SweepError(f"--out: {out} holds another sweep ({old.get('name')}); "
                             "use a new directory")
    else:
        write_text_atomic(meta, json.dumps({"name": sweep.name, "digest": sweep.digest,
                                            "points": len(sweep.points)}, indent=2) + "\n")
    n_todo, pending = _pending(sweep, out)
    head = list(itertools.islice(pending, COMPILE_FIRST_POINTS))
    todo = itertools.chain(head, pending)
    if workers > 1 or scheduler:  # the kernels compiled here, before any worker starts
        compile_first(_scenarios(sweep.base_raw, head),
                      lambda text: print(text, file=sys.stderr, flush=True))
    keep = str(out / "runs") if keep_results else None
    if keep:  # written by the workers: listed here, by the process that claimed out
        register(Path(keep))

    failed = 0
    t0 = time.perf_counter()
    with count_bar(len(sweep.points), sweep.name, "pt", not progress,
                   initial=len(sweep.points) - n_todo) as done:
        for row in _iter_results(sweep, todo, workers, scheduler, keep):
            key = f"{row['point']:05d}-{row['rep']:03d}"
            write_text_atomic(out / "points" / f"{key}.json",
                              json.dumps(row, default=str) + "\n")
            failed += row.get("status") != "ok"
            done(failed=failed)
    write_table(lambda: table_rows(_read_point(out / "points" / f"{p.key}.json", p)
                                   for p in sweep.points), out / "results.parquet")

    write_text_atomic(out / "versions.json", json.dumps(installed_versions(), indent=2) + "\n")
    elapsed = time.perf_counter() - t0
    write_text_atomic(out / "timings.json", json.dumps(
        {"ran": n_todo, "elapsed_s": elapsed,
         "points_per_s": n_todo / elapsed if elapsed > 0 and n_todo else None,
         "workers": workers, "scheduler": scheduler}, indent=2) + "\n")
    return pq.read_table(out / "results.parquet")
