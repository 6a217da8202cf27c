"""The time series as Parquet: float64 columns, the unit of each in its field metadata."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from armsync.atomic import write_atomic
from armsync.errors import InputError
from armsync.models.base import Array

#: Key of a field's unit in the Parquet schema's field metadata.
UNIT_KEY = b"unit"


def write_parquet(path: Path, names: list[str], data: Array, units: list[str | None]) -> Path:
    """Atomically write the columns ``data[:, i]`` named ``names[i]`` to ``path``.

    Field ``i`` carries ``{"unit": units[i]}`` as metadata, where that is not None.
    """
    fields = [pa.field(name, pa.float64(),
                       metadata=None if unit is None else {UNIT_KEY: unit.encode()})
              for name, unit in zip(names, units, strict=True)]
    table = pa.Table.from_arrays([pa.array(data[:, i], pa.float64()) for i in range(len(names))],
                                 schema=pa.schema(fields))
    return write_atomic(path, lambda f: pq.write_table(table, f))


def read_parquet(path: Path) -> tuple[list[str], Array]:
    """Column names and a float table ``(N, columns)`` of the Parquet file ``path``.

    Raises
    ------
    InputError
        If ``path`` is not a Parquet file or a column is not numeric (the message names it).
    """
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable Parquet file ({type(exc).__name__}: "
                         f"{exc})") from None
    cols = []
    for name, column in zip(table.column_names, table.columns, strict=True):
        if not (pa.types.is_floating(column.type) or pa.types.is_integer(column.type)):
            raise InputError(f"{path}: column {name}: expected numbers, got {column.type}")
        cols.append(column.to_numpy().astype(float))
    data = np.column_stack(cols) if cols else np.empty((table.num_rows, 0))
    return list(table.column_names), data
