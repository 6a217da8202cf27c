"""Leader recordings in a table: CSV (``pyarrow.csv``) or Parquet (``pyarrow.parquet``).

One column of time stamps [s] and one column per joint. A CSV file may begin with
comment lines starting with ``#`` (how it was made); the first other line is the
header, in UTF-8. An empty cell or ``nan`` in a joint column is a missing sample (NaN); in
the time column it is an error. A column the recording uses must be named once in the
header. Rows are counted from 1 at the first data row; for a CSV file the message also
gives the line of the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from armsync.errors import InputError
from armsync.recording.checks import check_path, unique_joints

#: Cell texts read as a missing sample (besides the empty cell).
MISSING = ("nan", "NaN", "NAN", "")


def comment_lines(path: Path) -> int:
    """The number of leading ``#`` lines (and blank lines) of a text file."""
    count = 0
    with path.open("rb") as f:
        for line in f:
            if line.startswith(b"#") or not line.strip():
                count += 1
            else:
                break
    return count


def _not_utf8(path: Path) -> str | None:
    """``line L: not UTF-8 text (...)`` for the first line that is not UTF-8, else None."""
    with path.open("rb") as f:
        for k, line in enumerate(f, 1):
            try:
                line.decode("utf-8")
            except UnicodeDecodeError as exc:
                return (f"line {k}: not UTF-8 text (byte {line[exc.start]:#04x} at column "
                        f"{exc.start + 1}); save the file as UTF-8")
    return None


def _open(path: Path, fmt: str) -> tuple[Any, list[str], int]:
    """``(table, columns, skip)``: a whole CSV or Parquet file, its columns, its ``#`` lines.

    Checked: a regular file (:func:`check_path`); a CSV file in UTF-8, else the line.
    """
    import pyarrow as pa

    check_path(path, fmt)
    skip = 0
    try:
        if fmt == "csv":
            from pyarrow import csv

            skip = comment_lines(path)
            table = csv.read_csv(path, read_options=csv.ReadOptions(skip_rows=skip),
                                 convert_options=csv.ConvertOptions(
                                     column_types=None, strings_can_be_null=False))
        else:
            import pyarrow.parquet as pq

            table = pq.read_table(path)
        columns = list(table.column_names)  # decodes the header: a Latin-1 name fails here
    except (pa.ArrowInvalid, OSError, UnicodeDecodeError) as exc:
        text = _not_utf8(path) if fmt == "csv" else None
        if text is not None:
            raise InputError(f"{path}: {text}") from None
        raise InputError(f"{path}: cannot be read as {fmt.upper()}: {exc}") from None
    return table, columns, skip


def table_columns(path: Path, fmt: str) -> list[str]:
    """The column names of a CSV (after its ``#`` lines) or Parquet recording.

    Raises
    ------
    InputError
        Naming the file: not a regular file, not UTF-8, or not CSV/Parquet.
    """
    return _open(path, fmt)[1]


def _once(path: Path, fmt: str, columns: list[str], used: list[str], skip: int) -> None:
    """Refuse a column the recording uses that the header names more than once."""
    for name in used:
        count = columns.count(name)
        if count > 1:
            where = f"line {skip + 1} (the header)" if fmt == "csv" else "the schema"
            raise InputError(f"{path}: {where}: column {name!r} appears {count} times; "
                             "name each column once")


def row_label(row: int, header_line: int = 0) -> str:
    """``row R`` (1: the first sample), with its line in a text file.

    ``header_line`` is the line of the header in a text file (0: not a text file).
    """
    return f"row {row} (line {row + header_line})" if header_line else f"row {row}"


def _where(fmt: str, row: int, skip: int) -> str:
    """``row R`` (1 at the first data row), with the file's line for CSV."""
    return row_label(row, skip + 1 if fmt == "csv" else 0)


def _floats(path: Path, fmt: str, name: str, cells: Any, skip: int) -> np.ndarray:
    """A column as floats; a cell that is no number is an error naming its row."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if pa.types.is_null(cells.type):  # every cell empty (or no rows): all missing
        return np.full(len(cells), np.nan)
    if pa.types.is_floating(cells.type) or pa.types.is_integer(cells.type):
        return np.asarray(cells.to_numpy(zero_copy_only=False), dtype=float)
    if not pa.types.is_string(cells.type) and not pa.types.is_large_string(cells.type):
        raise InputError(f"{path}: column {name!r}: expected numbers, the file holds "
                         f"{cells.type}")
    text = pc.utf8_trim_whitespace(cells).fill_null("")
    blank = np.isin(np.asarray(text.to_numpy(zero_copy_only=False), dtype=object),
                    MISSING)
    try:
        out = np.asarray(pc.cast(pc.if_else(pa.array(blank), "nan", text), pa.float64()),
                         dtype=float)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        for i, cell in enumerate(text.to_pylist()):
            try:
                float(cell)
            except ValueError:
                raise InputError(f"{path}: {_where(fmt, i + 1, skip)}, column {name!r}: "
                                 f"{cell!r} is not a number") from None
        raise
    return out


def read_table(spec: dict[str, Any], base: Path
               ) -> tuple[np.ndarray, np.ndarray, list[str], int]:
    """``(t, q_raw, names, skip)``: the file's stamps, joint columns and header offset.

    ``skip`` is the number of comment lines before the header (0 for Parquet). The
    stamps are as written (not rebased); the joint values in the file's units.

    Raises
    ------
    InputError
        Naming the file, and the row and column where one is at fault.
    """
    path = Path(spec["path"])
    path = path if path.is_absolute() else base / path
    fmt = spec["format"]
    tcol, jcols = spec["time_column"], list(spec["joint_columns"])
    table, columns, skip = _open(path, fmt)
    for name, key in ((tcol, "time_column"), *((c, "joint_columns") for c in jcols)):
        if name not in columns:
            raise InputError(f"{path}: column {name!r} (leader.recording.{key}) is not in "
                             f"the file; its columns are {', '.join(map(repr, columns))}")
    _once(path, fmt, columns, [tcol, *jcols], skip)
    unique_joints(jcols, path, "leader.recording.joint_columns")
    t = _floats(path, fmt, tcol, table.column(tcol).combine_chunks(), skip)
    q = np.column_stack([_floats(path, fmt, c, table.column(c).combine_chunks(), skip)
                         for c in jcols]) if jcols else np.zeros((t.size, 0))
    return t, q, jcols, skip


def read(spec: dict[str, Any], base: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(t, q, names)`` of a CSV or Parquet recording (the readers' common form).

    ``t`` [s] from 0 (taken relative to the first stamp), ``q`` ``(N, n)`` in the file's
    units, ``names`` the joint columns.
    """
    t, q, names, _ = read_table(spec, base)
    return (t - t[0] if t.size else t), q, names
