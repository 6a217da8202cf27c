"""The outcome of a run: named time series, the scenario, the status and the versions."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from armsync.config.scenario import Scenario
from armsync.models.base import Array, coordinate_count

Status = Literal["ok", "singular", "diverged", "interrupted"]
ArmName = Literal["leader", "virtual", "follower"]

#: Signals of a run, each an array of shape ``(len(t), n)``, in the order they are saved.
SIGNALS = ("x_d", "dx_d", "x_m", "dx_m", "x_v", "dx_v", "x", "dx", "e_v", "z", "e", "s",
           "q_m", "dq_m", "q_v", "q", "dq", "tau_m", "tau")


@dataclass(frozen=True)
class Failure:
    """Why and when a run stopped early."""

    arm: ArmName
    t_s: float
    reason: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"arm": self.arm, "t_s": self.t_s, "reason": self.reason}


@dataclass(frozen=True, eq=False)
class Result:
    """Time series of one closed-loop run, sampled at the controller rate.

    ``result["x_m"]`` is the leader's tip position, shape ``(len(result.t), n)``; see
    :data:`SIGNALS` for the names (suffix ``_m`` leader, ``_v`` virtual, none follower).
    """

    scenario: Scenario
    t: Array
    signals: dict[str, Array]
    status: Status
    failure: Failure | None
    wall_time_s: float
    versions: dict[str, str] = field(default_factory=dict)
    hardware: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> Array:
        """The signal called ``name``."""
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"unknown signal {name!r}; known: {', '.join(self.signals)}") from None

    @property
    def names(self) -> list[str]:
        """Signal names in saving order: :data:`SIGNALS`, then extras (``theta_hat``, ...)."""
        return [*SIGNALS, *[k for k in self.signals if k not in SIGNALS]]

    def to_pandas(self) -> Any:
        """A pandas DataFrame indexed by ``t`` (see :func:`armsync.results.export.to_pandas`)."""
        from armsync.results.export import to_pandas

        return to_pandas(self)

    def to_xarray(self) -> Any:
        """An xarray Dataset (see :func:`armsync.results.export.to_xarray`)."""
        from armsync.results.export import to_xarray

        return to_xarray(self)

    @property
    def t_end_s(self) -> float:
        """Time of the last sample [s]."""
        return float(self.t[-1]) if len(self.t) else 0.0

    def truncated(self, n_samples: int) -> Result:
        """The first ``n_samples`` samples of this result (used when a run stops early)."""
        return Result(self.scenario, self.t[:n_samples],
                      {k: v[:n_samples] for k, v in self.signals.items()},
                      self.status, self.failure, self.wall_time_s, self.versions, self.hardware)


#: The leader's and the follower's joint-space signals; all others have ``m`` components.
LEADER_JOINT_SIGNALS = frozenset({"q_m", "dq_m", "q_v", "tau_m"})
FOLLOWER_JOINT_SIGNALS = frozenset({"q", "dq", "tau"})


def signal_width(name: str, sc: Scenario) -> int:
    """Components of signal ``name``: the leader's or follower's joints, or ``m``."""
    if name in LEADER_JOINT_SIGNALS:
        return sc.leader.n
    return sc.follower.n if name in FOLLOWER_JOINT_SIGNALS else coordinate_count(sc.leader)


def row_width(sc: Scenario) -> int:
    """Width of the engines' sample rows: the widest signal, ``max(n_m, n)`` (>= ``m``)."""
    return max(sc.leader.n, sc.follower.n)


def empty_signals(n_samples: int, sc: Scenario) -> dict[str, Array]:
    """Preallocated, NaN-filled signal arrays, each of :func:`signal_width` components."""
    return {name: np.full((n_samples, signal_width(name, sc)), np.nan) for name in SIGNALS}
