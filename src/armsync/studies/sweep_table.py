"""The table of a sweep: its points' outcomes streamed into one Parquet file, a summary.

The outcomes are read twice, one file at a time: once for the columns and their types,
once to write them in batches, so the table of a million points never sits in memory as
rows.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from armsync.atomic import write_atomic

#: Rows per Parquet row group.
BATCH = 10_000
#: Columns of a point file that are not in the table.
_DROPPED = ("wall_time_s", "traceback")


def table_rows(rows: Iterable[dict[str, Any] | None]) -> Iterator[dict[str, Any]]:
    """The rows of the table: the readable outcomes, less their timing columns."""
    for row in rows:
        if row is not None:
            yield {k: v for k, v in row.items() if k not in _DROPPED}


def _arrow_type(kinds: set[type]) -> Any:
    """One type per column: numbers as float (integers alone as int), else text."""
    import pyarrow as pa

    if not kinds:
        return pa.null()
    if kinds <= {int, float}:
        return pa.int64() if kinds == {int} else pa.float64()
    if kinds == {bool}:
        return pa.bool_()
    return pa.string()


def _cell(value: Any, kind: Any) -> Any:
    import pyarrow as pa

    if value is None:
        return None
    if kind == pa.float64():
        return float(value)
    return str(value) if kind == pa.string() and not isinstance(value, str) else value


def write_table(rows: Callable[[], Iterable[dict[str, Any]]], path: Path) -> Path:
    """Write the rows that ``rows()`` yields as Parquet, atomically, in batches.

    ``rows`` is called twice (columns and types first, then the values): the columns are
    the union of the rows' keys in the order they first appear.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    kinds: dict[str, set[type]] = {}
    for row in rows():
        for k, v in row.items():
            kinds.setdefault(k, set())
            if v is not None:
                kinds[k].add(type(v))
    schema = pa.schema([(c, _arrow_type(k)) for c, k in kinds.items()])

    def write(f: IO[bytes]) -> None:
        with pq.ParquetWriter(f, schema) as writer:
            batch: list[dict[str, Any]] = []
            for row in rows():
                batch.append(row)
                if len(batch) == BATCH:
                    writer.write_table(_batch(batch, schema))
                    batch = []
            writer.write_table(_batch(batch, schema))

    return write_atomic(path, write)


def _batch(batch: list[dict[str, Any]], schema: Any) -> Any:
    import pyarrow as pa

    return pa.table({f.name: pa.array([_cell(r.get(f.name), f.type) for r in batch],
                                      type=f.type) for f in schema}, schema=schema)


#: Metrics the summary gives the spread of.
SUMMARY_METRICS = ("errors.sync.position.rms", "errors.estimate.position.rms",
                   "errors.coordination.position.at_end")


def summary(table: Any) -> str:
    """A one-screen summary of a sweep's ``pyarrow.Table``: counts, metric spreads."""
    names = set(table.column_names)
    status = Counter(str(s) for s in table.column("status").to_pylist()) if "status" in names \
        else Counter()
    lines = ["status: " + ", ".join(f"{s} {n}" for s, n in sorted(status.items()))]
    for col in SUMMARY_METRICS:
        if col not in names:
            continue
        vals = [v for v in table.column(col).to_pylist()
                if isinstance(v, int | float) and math.isfinite(v)]
        if vals:
            lines.append(f"{col:38s} min {min(vals):.3e}  median {np.median(vals):.3e}  "
                         f"max {max(vals):.3e}")
    return "\n".join(lines)
