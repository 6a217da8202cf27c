"""Units of the saved signals: one place for the CSV header, Parquet, pandas, xarray, docs.

The unit of a component depends on the arm's coordinates (see
:func:`armsync.models.base.coordinate_groups`): two-link and planar arms have positions in m;
``pose-zyx`` arms have components 1-3 in m and 4-6 (ZYX Euler angles) in rad, and
``planar-xyphi`` arms component 3 in rad. Joint-space signals are in rad (revolute joints) or
m (prismatic joints of a URDF arm), their torques in N m (or N).

==========================================  ==============================  =========
signals                                     kind                            unit
==========================================  ==============================  =========
``x_d x_m x_v e_v`` (leader), ``x e``       operational coordinates         m / rad
``dx_d dx_m dx_v`` (leader), ``dx s``       their rates                     m/s, rad/s
``z`` (leader)                              integral of ``e_v``, Eq. (11)   m s, rad s
``q_m q_v q_m_meas`` / ``q q_meas``         joint positions                 rad (m)
``dq_m dq_m_meas`` / ``dq dq_meas``         joint rates                     rad/s
``tau_m tau_m_cmd`` / ``tau tau_cmd``       joint torques                   N m (N)
``cond_J``                                  condition number                1
``link_age_s``                              age of the received sample      s
``theta_hat`` and any other signal          mixed or unknown                none
==========================================  ==============================  =========

A component without a unit gets no ``[unit]`` in the CSV header and no entry in the units of
the Parquet schema, the pandas ``attrs`` or the xarray ``attrs``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Literal, NamedTuple

from armsync.config.scenario import Scenario
from armsync.models.base import ArmModel, coordinate_count, coordinate_groups

Side = Literal["leader", "follower"]
Kind = Literal["coord", "coord_rate", "coord_integral", "joint", "joint_rate", "effort"]

#: Unit of the time axis ``t``.
TIME_UNIT = "s"
#: Unit of dimensionless signals (the SI and CF convention).
DIMENSIONLESS = "1"

#: The arm and the kind of each signal with a known unit.
_QUANTITIES: dict[str, tuple[Side, Kind]] = {
    "x_d": ("leader", "coord"), "dx_d": ("leader", "coord_rate"),
    "x_m": ("leader", "coord"), "dx_m": ("leader", "coord_rate"),
    "x_v": ("leader", "coord"), "dx_v": ("leader", "coord_rate"),
    "e_v": ("leader", "coord"), "z": ("leader", "coord_integral"),
    "x": ("follower", "coord"), "dx": ("follower", "coord_rate"),
    "e": ("follower", "coord"), "s": ("follower", "coord_rate"),
    "q_m": ("leader", "joint"), "dq_m": ("leader", "joint_rate"), "q_v": ("leader", "joint"),
    "q": ("follower", "joint"), "dq": ("follower", "joint_rate"),
    "tau_m": ("leader", "effort"), "tau": ("follower", "effort"),
    "q_m_meas": ("leader", "joint"), "dq_m_meas": ("leader", "joint_rate"),
    "q_meas": ("follower", "joint"), "dq_meas": ("follower", "joint_rate"),
    "tau_m_cmd": ("leader", "effort"), "tau_cmd": ("follower", "effort"),
}
_DIMENSIONLESS_SIGNALS = frozenset({"cond_J"})
_LABEL = re.compile(r"^(.*?) \[(.*)\]$")


class Column(NamedTuple):
    """One saved column: its name (``x_m_1``), signal, component (from 1) and unit."""

    name: str
    signal: str
    component: int
    unit: str | None


def _prismatic(arm: ArmModel, k: int) -> bool:
    """Whether joint ``k`` (from 1) of ``arm`` is prismatic (only URDF arms have such)."""
    model = getattr(arm, "model", None)
    joints = getattr(model, "joints", None)
    if joints is None:
        return False
    short = str(joints[k].shortname())  # joints[0] is the universe
    return short.startswith("JointModelP") and not short.startswith("JointModelPlanar")


def signal_unit(signal: str, component: int, scenario: Scenario) -> str | None:
    """The unit of component ``component`` (from 1) of ``signal`` in a run of ``scenario``.

    Parameters
    ----------
    signal : str
        A signal name of :data:`armsync.results.result.SIGNALS`, of the realistic engine
        (``q_m_meas``, ``tau_cmd``, ``cond_J``, ...) or any other (``theta_hat``).
    component : int
        The component, from 1 (as in the column ``<signal>_<component>``).
    scenario : Scenario
        The run's scenario: its arms' coordinates and joints set the units.

    Returns
    -------
    str or None
        An SI unit (``"m"``, ``"rad/s"``, ``"N m"``, ``"1"``), or None where the signal's
        unit is not known or not one unit (``theta_hat``: parameters of mixed units).
    """
    if signal in _DIMENSIONLESS_SIGNALS:
        return DIMENSIONLESS
    if signal == "link_age_s":  # [link]: t minus the stamp of the sample held
        return TIME_UNIT
    if signal not in _QUANTITIES:
        return None
    side, kind = _QUANTITIES[signal]
    arm: ArmModel = scenario.leader if side == "leader" else scenario.follower
    size = coordinate_count(arm) if kind.startswith("coord") else arm.n
    if not 1 <= component <= size:
        raise ValueError(f"{signal}: component {component} outside 1..{size}")
    if kind.startswith("coord"):
        base = next(unit for _, part, unit in coordinate_groups(arm)
                    if part.start <= component - 1 < part.stop)
    else:
        base = "m" if _prismatic(arm, component) else "rad"
    if kind in ("coord_rate", "joint_rate"):
        return f"{base}/s"
    if kind == "coord_integral":
        return f"{base} s"
    if kind == "effort":
        return "N" if base == "m" else "N m"
    return base


def columns(widths: Iterable[tuple[str, int]], scenario: Scenario) -> list[Column]:
    """The columns of signals ``(name, number of components)``, in that order, with units."""
    return [Column(f"{name}_{k}", name, k, signal_unit(name, k, scenario))
            for name, width in widths for k in range(1, width + 1)]


def label(name: str, unit: str | None) -> str:
    """A CSV header cell: ``"x_m_1 [m]"``, or the bare name where the unit is not known."""
    return name if unit is None else f"{name} [{unit}]"


def split_label(text: str) -> tuple[str, str | None]:
    """``("x_m_1", "m")`` of ``"x_m_1 [m]"``; ``(text, None)`` of a cell without a unit."""
    match = _LABEL.match(text.strip())
    return (match.group(1), match.group(2)) if match else (text.strip(), None)
