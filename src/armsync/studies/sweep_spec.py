"""The grammar of a sweep file: its keys, the draws of ``[random]``, the combinations.

Every check here runs before any point does; a message names the key (``grid.X``,
``random.X``, ``overrides``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeAlias, overload

import numpy as np

from armsync.config.files import TABLES
from armsync.errors import InputError

#: The distributions of ``[random]`` and the keys each takes besides ``dist``.
DISTRIBUTIONS = {"uniform": ("low", "high"), "loguniform": ("low", "high"),
                 "normal": ("mean", "std"), "choice": ("values",), "integers": ("low", "high")}


#: Draws of one ``[random]`` field: a float or integer array, one row a draw.
Array: TypeAlias = "np.ndarray[Any, Any]"


class SweepError(InputError):
    """An invalid sweep file; the message names the key."""


def table(doc: dict[str, Any], name: str) -> dict[str, Any]:
    """``doc[name]`` (empty if absent), which must be a table."""
    value = doc.get(name, {})
    if not isinstance(value, dict):
        raise SweepError(f"{name}: expected a table of \"table.field\" = value, got {value!r}")
    return value


def set_key(raw: dict[str, Any], dotted: str, value: Any) -> None:  # nested tables are copied
    """Set the dotted scenario field ``dotted`` of ``raw`` to ``value``."""
    *tables, field = dotted.split(".")
    node = raw
    for name in tables:
        node[name] = dict(node.get(name) or {})
        node = node[name]
    node[field] = value


def check_key(key: str, where: str) -> None:
    """Raise :class:`SweepError` unless ``key`` is ``table.field`` of a scenario table."""
    table, dot, field = key.partition(".")
    if not dot or table not in TABLES or not field:
        raise SweepError(f"{where}.{key}: not a scenario field (expected table.field with a "
                         f"table among {', '.join(TABLES)})")


def _draw(spec: Any, key: str, count: int, rng: np.random.Generator) -> Array | _Choice:
    if not isinstance(spec, dict) or spec.get("dist") not in DISTRIBUTIONS:
        raise SweepError(f"random.{key}: expected a table with dist = one of "
                         f"{', '.join(DISTRIBUTIONS)}")
    dist = spec["dist"]
    unknown = sorted(set(spec) - {"dist", *DISTRIBUTIONS[dist]})
    if unknown:
        raise SweepError(f"random.{key}: unknown parameter {unknown[0]!r} for {dist!r}; "
                         f"expected {', '.join(DISTRIBUTIONS[dist])}")
    if dist == "choice" and (not isinstance(spec.get("values"), list) or not spec["values"]):
        raise SweepError(f"random.{key}: choice needs values = a non-empty list")
    if dist == "loguniform" and not (np.all(np.asarray(spec.get("low", 1.0)) > 0)
                                     and np.all(np.asarray(spec.get("high", 1.0)) > 0)):
        raise SweepError(f"random.{key}: loguniform needs low and high > 0")
    try:
        if dist == "choice":
            return _Choice(list(spec["values"]), rng.integers(0, len(spec["values"]), count))
        if dist == "integers":
            return rng.integers(spec["low"], spec["high"], count)
        low, high = np.asarray(spec.get("low", 0.0), float), np.asarray(spec.get("high", 1.0),
                                                                        float)
        if dist == "uniform":
            return rng.uniform(low, high, (count, *low.shape))
        if dist == "loguniform":
            return np.exp(rng.uniform(np.log(low), np.log(high), (count, *low.shape)))
        return rng.normal(np.asarray(spec["mean"], float), np.asarray(spec["std"], float),
                          (count, *np.shape(spec["mean"])))
    except (KeyError, TypeError, ValueError) as exc:
        raise SweepError(f"random.{key}: bad parameters for {dist!r}: {exc}") from None


@dataclass(frozen=True, eq=False)
class _Choice:
    """Draws of ``choice``: the values and the drawn index of each draw."""

    values: list[Any]
    index: Array


def _pick(column: Array | _Choice, i: int) -> Any:
    """Draw ``i`` of a column of draws, as a TOML-ready value (float, int, list)."""
    if isinstance(column, _Choice):
        return column.values[int(column.index[i])]
    v = column[i]
    return v.tolist() if isinstance(v, np.ndarray) else v.item()


def _signature(value: Any) -> str:
    """The type skeleton of a value: numbers by their type, strings and booleans as they are.

    Two values with one signature are accepted or rejected alike by the scenario's type
    checks, so one point per (field, signature) checks them all.
    """
    if isinstance(value, bool | str):
        return repr(value)
    if isinstance(value, int | float):
        return type(value).__name__
    if isinstance(value, list):
        return "[" + ",".join(_signature(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{_signature(v)}" for k, v in sorted(value.items())) + "}"
    return type(value).__name__


class Combinations(Sequence[dict[str, Any]]):
    """The combinations of a sweep file, each made when it is asked for.

    Combination ``i`` is the cartesian product of ``[grid]`` (the first key slowest), then
    the zipped rows of ``[list]``, then the ``count`` draws of ``[random]`` (fastest). A
    1000 x 1000 grid or a million draws cost the value lists, not a million tables.
    """

    def __init__(self, grid: dict[str, list[Any]], lists: dict[str, list[Any]],
                 draws: dict[str, Array | _Choice], count: int) -> None:
        self.grid, self.lists, self.draws = grid, lists, draws
        self.n_rows = len(next(iter(lists.values()))) if lists else 1
        self.n_draws = count if draws else 1
        self.n_grid = math.prod(len(v) for v in grid.values())

    def __len__(self) -> int:
        return self.n_grid * self.n_rows * self.n_draws

    @overload
    def __getitem__(self, i: int) -> dict[str, Any]: ...
    @overload
    def __getitem__(self, i: slice) -> list[dict[str, Any]]: ...

    def __getitem__(self, i: int | slice) -> dict[str, Any] | list[dict[str, Any]]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        rest, r = divmod(i % len(self), self.n_draws)
        g, row = divmod(rest, self.n_rows)
        picks: list[int] = []
        for values in reversed(self.grid.values()):
            g, k = divmod(g, len(values))
            picks.append(k)
        combo = {key: values[k] for (key, values), k in zip(self.grid.items(), reversed(picks),
                                                             strict=True)}
        combo.update({key: values[row] for key, values in self.lists.items()})
        combo.update({key: _pick(col, r) for key, col in self.draws.items()})
        return combo

    def representatives(self) -> list[int]:
        """Indices of combinations that hold every (field, value signature) at least once."""
        found: set[int] = set()
        seen: set[tuple[str, str]] = set()
        strides, stride = {}, self.n_rows * self.n_draws
        for key, values in reversed(self.grid.items()):
            strides[key] = stride
            stride *= len(values)
        columns: list[tuple[str, int, int, Any]] = [
            (key, len(v), strides[key], v.__getitem__) for key, v in self.grid.items()]
        columns += [(key, self.n_rows, self.n_draws, v.__getitem__)
                    for key, v in self.lists.items()]
        columns += [(key, self.n_draws, 1, lambda i, c=c: _pick(c, i))
                    for key, c in self.draws.items()]
        for key, n, step, get in columns:
            for k in range(n):
                sig = (key, _signature(get(k)))
                if sig not in seen:
                    seen.add(sig)
                    found.add(k * step)
        return sorted(found) or [0]


def combinations(doc: dict[str, Any], rng: np.random.Generator) -> Combinations:
    """The combinations of ``doc``'s ``[grid]``, ``[list]`` and ``[random]``, checked."""
    grid = table(doc, "grid")
    for key, values in grid.items():
        check_key(key, "grid")
        if not isinstance(values, list) or not values:
            raise SweepError(f"grid.{key}: expected a non-empty list of values")
    lists = table(doc, "list")
    if lists:
        lengths = {len(v) if isinstance(v, list) else -1 for v in lists.values()}
        if len(lengths) != 1 or -1 in lengths or 0 in lengths:
            raise SweepError("list: every entry must be a non-empty list, all of the same "
                             "length")
        for key in lists:
            check_key(key, "list")
    rand = dict(table(doc, "random"))
    count, draws = 1, {}
    if rand:
        count = rand.pop("count", None)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise SweepError("random.count: expected an integer >= 1")
        for key, spec in rand.items():
            check_key(key, "random")
            draws[key] = _draw(spec, key, count, rng)
    return Combinations(grid, lists, draws, count)
