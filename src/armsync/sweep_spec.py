"""The grammar of a sweep file: its keys, the draws of ``[random]``, the combinations.

Every check here runs before any point does; a message names the key (``grid.X``,
``random.X``, ``overrides``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armsync.errors import InputError
from armsync.scenario import _TABLES

#: The distributions of ``[random]`` and the keys each takes besides ``dist``.
DISTRIBUTIONS = {"uniform": ("low", "high"), "loguniform": ("low", "high"),
                 "normal": ("mean", "std"), "choice": ("values",), "integers": ("low", "high")}


class SweepError(InputError):
    """An invalid sweep file; the message names the key."""


def table(doc: dict[str, Any], name: str) -> dict[str, Any]:
    """``doc[name]`` (empty if absent), which must be a table."""
    value = doc.get(name, {})
    if not isinstance(value, dict):
        raise SweepError(f"{name}: expected a table of \"table.field\" = value, got {value!r}")
    return value


def _set(raw: dict[str, Any], dotted: str, value: Any) -> None:  # nested tables are copied
    *tables, field = dotted.split(".")
    node = raw
    for name in tables:
        node[name] = dict(node.get(name) or {})
        node = node[name]
    node[field] = value


def _check_key(key: str, where: str) -> None:
    table, dot, field = key.partition(".")
    if not dot or table not in _TABLES or not field:
        raise SweepError(f"{where}.{key}: not a scenario field (expected table.field with a "
                         f"table among {', '.join(_TABLES)})")


def _draw(spec: Any, key: str, count: int, rng: np.random.Generator) -> list[Any]:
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
            values = spec["values"]
            return [values[int(i)] for i in rng.integers(0, len(values), count)]
        if dist == "integers":
            return [int(v) for v in rng.integers(spec["low"], spec["high"], count)]
        low, high = np.asarray(spec.get("low", 0.0), float), np.asarray(spec.get("high", 1.0),
                                                                        float)
        if dist == "uniform":
            arr = rng.uniform(low, high, (count, *low.shape))
        elif dist == "loguniform":
            arr = np.exp(rng.uniform(np.log(low), np.log(high), (count, *low.shape)))
        else:
            arr = rng.normal(np.asarray(spec["mean"], float), np.asarray(spec["std"], float),
                             (count, *np.shape(spec["mean"])))
    except (KeyError, TypeError, ValueError) as exc:
        raise SweepError(f"random.{key}: bad parameters for {dist!r}: {exc}") from None
    return [v.tolist() if isinstance(v, np.ndarray) else float(v) for v in arr]


def _combinations(doc: dict[str, Any], rng: np.random.Generator) -> list[dict[str, Any]]:
    combos: list[dict[str, Any]] = [{}]
    grid = table(doc, "grid")
    for key, values in grid.items():
        _check_key(key, "grid")
        if not isinstance(values, list) or not values:
            raise SweepError(f"grid.{key}: expected a non-empty list of values")
        combos = [{**c, key: v} for c in combos for v in values]
    lists = table(doc, "list")
    if lists:
        lengths = {len(v) if isinstance(v, list) else -1 for v in lists.values()}
        if len(lengths) != 1 or -1 in lengths:
            raise SweepError("list: every entry must be a list, all of the same length")
        for key in lists:
            _check_key(key, "list")
        zipped = [dict(zip(lists, vals, strict=True)) for vals in zip(*lists.values(),
                                                                      strict=True)]
        combos = [{**c, **z} for c in combos for z in zipped]
    rand = dict(table(doc, "random"))
    if rand:
        count = rand.pop("count", None)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise SweepError("random.count: expected an integer >= 1")
        draws = {}
        for key, spec in rand.items():
            _check_key(key, "random")
            draws[key] = _draw(spec, key, count, rng)
        combos = [{**c, **{k: v[i] for k, v in draws.items()}} for c in combos
                  for i in range(count)]
    return combos
