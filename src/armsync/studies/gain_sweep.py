"""Gain sweeps that test the practical-stability claim: ``L1 = L2 = k I`` over a range of k.

Each point is a new scenario built with :func:`dataclasses.replace` and run by the same
:func:`armsync.simulate`. ``K_p``, ``K_d`` are either kept at the scenario's values
(``"fixed"``, the paper's Sect. 6 choice) or follow the design rule (31) (``"design"``):
the margins ``Lambda_m K_pm - 1`` and ``K_dm - max(1 - F_m, 0)`` of (31) must grow in
proportion to ``c``, which is proportional to ``L1_M = k``; the rule is anchored so that
k = 1 gives the scenario's own gains (it holds the ``delta_e`` those gains imply). It does
not credit the friction ``F_m`` to ``K_d`` (which (31) would allow), so that ``K_d`` stays
positive for small k.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np

from armsync.analysis.metrics import follower_view
from armsync.analysis.theory import opspace_bounds_on_path
from armsync.config.scenario import Scenario
from armsync.engines.simulator import simulate
from armsync.errors import InputError
from armsync.models.base import coordinate_count
from armsync.results.result import Result
from armsync.studies.parallel import map_ordered

Rule = Literal["fixed", "design"]
RULES: tuple[Rule, ...] = ("fixed", "design")
DEFAULT_KS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
#: Window of the empirical ultimate bounds [s].
BOUND_WINDOW = (10.0, 25.0)
#: Columns of ``gain_sweep.csv``: the specified ones first, then extras.
COLUMNS = ("k", "kp_kd_rule", "bound_estimate_m", "bound_sync_m", "bound_estimate_velocity_mps",
           "status", "bound_coordination_m", "failure_t_s", "K_p", "K_d", "wall_time_s")


def _emin(A: np.ndarray) -> float:
    return float(np.min(np.linalg.eigvalsh(A)))


def scaled_scenario(sc: Scenario, k: float, rule: Rule) -> Scenario:
    """``sc`` with ``L1 = L2 = k I`` and ``K_p``, ``K_d`` by ``rule`` (module docstring)."""
    if not (math.isfinite(k) and k > 0.0):
        raise InputError(f"k: must be a finite number > 0, got {k!r}")
    if rule not in RULES:
        raise InputError(f"kp_kd_rule: expected one of {', '.join(RULES)}, got {rule!r}")
    n = coordinate_count(sc.leader)
    virtual = dataclasses.replace(sc.virtual, L1=k * np.eye(n), L2=k * np.eye(n))
    fc = sc.follower_control
    if rule == "design":
        lam_m, kp_m, kd_m = _emin(fc.Lambda), _emin(fc.K_p), _emin(fc.K_d)
        F_m = opspace_bounds_on_path(sc.follower, sc.path).F_m
        f = max(1.0 - F_m, 0.0)
        rho_p = (1.0 + (lam_m * kp_m - 1.0) * k) / (lam_m * kp_m)
        rho_d = (f + (kd_m - f) * k) / kd_m
        fc = dataclasses.replace(fc, K_p=rho_p * fc.K_p, K_d=rho_d * fc.K_d)
    return dataclasses.replace(sc, name=f"{sc.name}-k{k:g}-{rule}", virtual=virtual,
                               follower_control=fc)


def _sup(result: Result, a: str, b: str, mapped: bool = False) -> float | None:
    """The largest ``|a - b|`` over :data:`BOUND_WINDOW`; ``mapped``: against the mapped leader.

    ``mapped`` compares the follower with ``A x + o`` of the leader's signals
    (:func:`armsync.analysis.metrics.follower_view`), as the metrics do.
    """
    t = result.t
    w = (t >= BOUND_WINDOW[0] - 1e-9) & (t <= BOUND_WINDOW[1] + 1e-9)
    if not np.any(w):
        return None
    src = follower_view(result) if mapped else result
    return float(np.max(np.linalg.norm(src[a][w] - src[b][w], axis=1)))


def sweep_row(result: Result, k: float, rule: Rule) -> dict[str, Any]:
    """One table row: the empirical bounds over :data:`BOUND_WINDOW` and the status."""
    fc = result.scenario.follower_control
    return {
        "k": k, "kp_kd_rule": rule,
        "bound_estimate_m": _sup(result, "x_v", "x_m"),
        "bound_sync_m": _sup(result, "x", "x_m", mapped=True),
        "bound_coordination_m": _sup(result, "x", "x_v", mapped=True),
        "bound_estimate_velocity_mps": _sup(result, "dx_v", "dx_m"),
        "status": result.status,
        "failure_t_s": result.failure.t_s if result.failure else None,
        "K_p": _emin(fc.K_p), "K_d": _emin(fc.K_d), "wall_time_s": result.wall_time_s,
    }


def _run_point(args: tuple[Scenario, float, Rule]) -> dict[str, Any]:
    sc, k, rule = args
    return sweep_row(simulate(scaled_scenario(sc, k, rule)), k, rule)


def gain_sweep(sc: Scenario, ks: Sequence[float] = DEFAULT_KS,
               rules: Sequence[Rule] = RULES, *, workers: int = 1,
               on_done: Callable[[], None] | None = None) -> list[dict[str, Any]]:
    """Run every ``(k, rule)`` point; rows in the order of ``rules`` then ``ks``.

    Scenarios are validated before anything runs. ``workers > 1`` uses a process pool;
    the rows do not depend on the number of workers. ``on_done()`` follows each point.
    """
    points = [(sc, float(k), rule) for rule in rules for k in ks]
    for _, k, rule in points:
        try:
            scaled_scenario(sc, k, rule)  # reject bad input before any run
        except InputError:
            raise
        except ValueError as exc:
            raise InputError(f"k = {k:g}, {rule}: {exc}") from None
    return map_ordered(_run_point, points, workers, on_done)


def fitted_slopes(rows: Sequence[dict[str, Any]], column: str) -> dict[str, float | None]:
    """Least-squares slope of ``log(column)`` against ``log(k)`` per rule, over ok rows."""
    out: dict[str, float | None] = {}
    for rule in sorted({r["kp_kd_rule"] for r in rows}):
        pts = [(r["k"], r[column]) for r in rows
               if r["kp_kd_rule"] == rule and r["status"] == "ok" and r[column]]
        if len(pts) < 2:
            out[rule] = None
            continue
        x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
        out[rule] = float(np.polyfit(x, y, 1)[0])
    return out
