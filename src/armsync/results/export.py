"""A run's time series as a pandas DataFrame or an xarray Dataset, with units.

pandas and xarray are optional (extra ``data``: ``pip install 'armsync[data]'``); they are
imported on first use. The units are those of :func:`armsync.results.units.signal_unit`, the same
as in the header of ``timeseries.csv``.

This module takes any object shaped like :class:`armsync.results.result.Result` and does not
import it (``Result.to_pandas`` and ``Result.to_xarray`` call it: no import circle).
"""

from __future__ import annotations

import importlib
from typing import Any, Protocol

import numpy as np

from armsync.config.scenario import Scenario
from armsync.errors import InputError
from armsync.models.base import Array
from armsync.results.units import TIME_UNIT, columns, signal_unit

EXTRA_HINT = "pip install 'armsync[data]'"
#: Dimension of the components of the arms' signals (length n, coordinate 1..n).
COMPONENT = "component"


class ResultLike(Protocol):
    """What the conversions read of a :class:`armsync.results.result.Result`."""

    @property
    def scenario(self) -> Scenario: ...  # noqa: D102
    @property
    def t(self) -> Array: ...  # noqa: D102
    @property
    def status(self) -> str: ...  # noqa: D102
    @property
    def failure(self) -> Any: ...  # noqa: D102
    @property
    def wall_time_s(self) -> float: ...  # noqa: D102
    @property
    def names(self) -> list[str]: ...  # noqa: D102
    def __getitem__(self, name: str) -> Array: ...


def _require(module: str, what: str) -> Any:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise InputError(f"{what} needs {module}, in the optional extra: {EXTRA_HINT} "
                         f"({exc})") from None


def _failure(result: ResultLike) -> dict[str, Any] | None:
    return None if result.failure is None else dict(result.failure.as_dict())


def to_pandas(result: ResultLike) -> Any:
    """The time series as a DataFrame: index ``t`` [s], one column per component.

    Columns are named as in ``timeseries.csv`` without the unit: ``x_m_1``, ``tau_2``, ...
    ``df.attrs`` holds ``units`` (column -> unit, for the columns whose unit is known, and
    ``t``), ``scenario`` (its name), ``status``, ``failure`` (a dict, or None) and
    ``wall_time_s``.

    Raises
    ------
    InputError
        If pandas is not installed (naming the extra ``data``).
    """
    pd = _require("pandas", "Result.to_pandas")
    widths = [(name, result[name].shape[1]) for name in result.names]
    cols = columns(widths, result.scenario)
    data = np.column_stack([result[name] for name in result.names])
    df = pd.DataFrame(data, index=pd.Index(result.t, name="t"), columns=[c.name for c in cols])
    df.attrs = {
        "units": {"t": TIME_UNIT, **{c.name: c.unit for c in cols if c.unit is not None}},
        "scenario": result.scenario.name, "status": result.status,
        "failure": _failure(result), "wall_time_s": float(result.wall_time_s)}
    return df


def to_xarray(result: ResultLike) -> Any:
    """The time series as a Dataset: one variable per signal, coordinate ``t`` [s].

    A variable has dims ``(t, component)``, ``component`` = 1..n for the arms' signals; a
    signal of another width (``theta_hat``, ``cond_J``) has its own dimension
    ``<signal>_component``. ``attrs["units"]`` of a variable is its unit, or for signals of
    mixed units (``pose-zyx`` coordinates: m, m, m, rad, rad, rad) the units of its
    components joined by ``", "``; a signal without a known unit has none. The Dataset's
    attrs: ``scenario`` (name), ``status``, ``failure`` ("" or ``"<arm> at t = <t> s:
    <reason>"``), ``wall_time_s`` (all netCDF-ready).

    Raises
    ------
    InputError
        If xarray is not installed (naming the extra ``data``).
    """
    xr = _require("xarray", "Result.to_xarray")
    n = result["x_m"].shape[1]
    data_vars, coords = {}, {"t": ("t", result.t, {"units": TIME_UNIT})}
    for name in result.names:
        values = result[name]
        k = values.shape[1]
        dim = COMPONENT if k == n else f"{name}_{COMPONENT}"
        coords.setdefault(dim, (dim, np.arange(1, k + 1), {}))
        units = [signal_unit(name, i, result.scenario) for i in range(1, k + 1)]
        attrs = {}
        if None not in units:
            attrs["units"] = units[0] if len(set(units)) == 1 else ", ".join(map(str, units))
        data_vars[name] = (("t", dim), values, attrs)
    fail = result.failure
    return xr.Dataset(data_vars, coords=coords, attrs={
        "scenario": result.scenario.name, "status": result.status,
        "failure": "" if fail is None else f"{fail.arm} at t = {fail.t_s:g} s: {fail.reason}",
        "wall_time_s": float(result.wall_time_s)})
