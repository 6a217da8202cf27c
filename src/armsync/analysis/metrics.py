"""The metrics of ``metrics.json``, computed from a :class:`~armsync.results.result.Result`.

Definitions (all norms Euclidean over the error vector at one sample):

* errors ``sync = x - x_m``, ``estimate = x_v - x_m``, ``coordination = x - x_v``,
  ``x_m`` and ``x_v`` mapped into the follower's space by ``[mapping]`` in ``sync`` and
  ``coordination`` (:func:`follower_view`; without ``[mapping]`` they are as recorded);
  velocities ``dx - dx_m``, ``dx_v - dx_m``, ``dx - dx_v`` with ``dx_v`` from Eq. (19);
  for arms with an orientation group (``pose-zyx``, ``planar-xyphi``) ``position`` and
  ``velocity`` use the position coordinates only, and ``orientation`` [rad] and
  ``orientation_rate`` [rad/s] are added for the angles;
* ``peak``: the largest norm over the samples in the window ``[5, 25]`` s (both ends
  included); ``rms``: ``sqrt(mean(norm^2))`` over those samples; ``at_25``: the norm at
  the sample ``t = 25`` s; ``at_end``: the norm at the last sample. A window past the
  end of a stopped run is clipped to the data; a value with no sample is ``null``;
* ``settling_time_s``: the earliest sample time from which ``|x - x_m|`` stays strictly
  below 1 cm (1 mm) to the last sample; ``null`` if the last sample is not below;
* ``max_abs_joint_torque_Nm``: the largest ``|tau_i|`` per joint over all samples;
* ``torque_rating_Nm``: each arm's joint torque ratings (``tau_max*`` of a two-link arm,
  the URDF ``effort``; ``null``: none given); ``torque_rating_exceeded``: per arm, each
  joint whose ``|tau_i|`` went above its rating, with the first time and the peak ratio;
* ``t_end_s``: the time the simulation reached (the failure time for a stopped run);
* ``hardware`` (only for runs with a MuJoCo plant, sensors or actuator limits): the
  fraction of control updates in which an actuator limit changed the command, and the
  fraction of sensor samples dropped, per arm.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from armsync.analysis.redundancy import nullspace_metrics
from armsync.models.base import Array, coordinate_groups, torque_rating
from armsync.models.mapping import map_record, map_series
from armsync.results.result import Result

#: The window of the error statistics [s].
WINDOW_S = (5.0, 25.0)
#: Time of the ``at_25`` value [s].
T_AT = 25.0
#: Settling thresholds [m].
SETTLING_M = {"1cm": 0.01, "1mm": 0.001}
#: Half a sample period, as a fraction of it: how far a sample may sit from a nominal time.
_HALF = 0.5

ERROR_PAIRS = {
    "sync": (("x", "x_m"), ("dx", "dx_m")),
    "estimate": (("x_v", "x_m"), ("dx_v", "dx_m")),
    "coordination": (("x", "x_v"), ("dx", "dx_v")),
}


def _opt(value: float) -> float | None:
    return None if not math.isfinite(value) else float(value)


def error_norm(result: Result | Mapping[str, Array], a: str, b: str,
               part: slice = slice(None)) -> Array:
    """Per-sample Euclidean norm of ``result[a] - result[b]`` over the coordinates ``part``.

    ``result`` is a run or its signals by name (as
    :func:`armsync.results.timeseries.read_timeseries`
    gives them).
    """
    return np.linalg.norm((result[a] - result[b])[:, part], axis=1)


def follower_view(result: Result) -> dict[str, Array]:
    """``x``, ``dx``, and ``x_m``, ``dx_m``, ``x_v``, ``dx_v`` in the follower's space.

    Mapped by the scenario's ``[mapping]`` with the same
    :func:`~armsync.models.mapping.map_reference` as the follower's reference.
    """
    wm = result.scenario.workspace_map
    P = map_record(wm.A, wm.o, not wm.identity)[0]
    view = {"x": result["x"], "dx": result["dx"]}
    for a, b in (("x_m", "dx_m"), ("x_v", "dx_v")):
        view[a], view[b] = map_series(P, result[a], result[b])
    return view


def error_stats(t: Array, norm: Array, dt: float) -> dict[str, float | None]:
    """``peak``, ``rms`` over the window, and the values at 25 s and at the end."""
    tol = _HALF * dt
    in_window = (t >= WINDOW_S[0] - tol) & (t <= WINDOW_S[1] + tol)
    w = norm[in_window]
    at = np.flatnonzero(np.abs(t - T_AT) <= tol)
    return {
        "peak": _opt(float(np.max(w))) if w.size else None,
        "rms": _opt(float(np.sqrt(np.mean(w**2)))) if w.size else None,
        "at_25": _opt(float(norm[at[0]])) if at.size else None,
        "at_end": _opt(float(norm[-1])) if norm.size else None,
    }


def settling_time(t: Array, norm: Array, threshold: float) -> float | None:
    """Earliest sample time from which ``norm`` stays strictly below ``threshold``."""
    if norm.size == 0 or not norm[-1] < threshold:
        return None
    above = np.flatnonzero(~(norm < threshold))
    return float(t[0]) if above.size == 0 else float(t[above[-1] + 1])


def compute_metrics(result: Result) -> dict[str, Any]:
    """The ``metrics.json`` dictionary of a run (definitions in the module docstring)."""
    t = result.t
    dt = result.scenario.simulation.dt
    groups = coordinate_groups(result.scenario.leader)
    p_part = groups[0][1]
    errors: dict[str, dict[str, Any]] = {}
    mapped = follower_view(result)
    for name, (pos, vel) in ERROR_PAIRS.items():
        src = result if name == "estimate" else mapped  # x against the mapped leader
        errors[name] = {
            "position": error_stats(t, error_norm(src, *pos, p_part), dt),
            "velocity": error_stats(t, error_norm(src, *vel, p_part), dt),
        }
        for _, part, _ in groups[1:]:
            errors[name]["orientation"] = error_stats(t, error_norm(src, *pos, part), dt)
            errors[name]["orientation_rate"] = error_stats(t, error_norm(src, *vel, part), dt)
    sync = error_norm(mapped, "x", "x_m", p_part)
    t_end = result.failure.t_s if result.failure is not None else result.t_end_s
    return {
        "scenario": result.scenario.name,
        "status": result.status,
        "t_end_s": float(t_end),
        "failure": result.failure.as_dict() if result.failure is not None else None,
        "window_s": [WINDOW_S[0], WINDOW_S[1]],
        "errors": errors,
        "settling_time_s": {k: settling_time(t, sync, v) for k, v in SETTLING_M.items()},
        "max_abs_joint_torque_Nm": {
            "leader": _max_abs(result["tau_m"]),
            "follower": _max_abs(result["tau"]),
        },
        **_ratings(result),
        **nullspace_metrics(result),  # a redundant follower's self-motion (or nothing)
        "wall_time_s": float(result.wall_time_s),
        **({"hardware": result.hardware} if result.hardware else {}),
    }


def _ratings(result: Result) -> dict[str, Any]:
    """``torque_rating_Nm`` and ``torque_rating_exceeded`` of the two arms."""
    ratings, exceeded = {}, {}
    for arm, model, name in (("leader", result.scenario.leader, "tau_m"),
                             ("follower", result.scenario.follower, "tau")):
        rating = torque_rating(model)
        ratings[arm] = [None if not math.isfinite(r) else float(r) for r in rating]
        tau = np.abs(result[name])
        exceeded[arm] = [
            {"joint": j + 1, "first_t_s": float(result.t[np.argmax(tau[:, j] > rating[j])]),
             "peak_over_rating": float(np.max(tau[:, j]) / rating[j])}
            for j in range(tau.shape[1]) if tau.shape[0] and np.any(tau[:, j] > rating[j])]
    return {"torque_rating_Nm": ratings, "torque_rating_exceeded": exceeded}


def _max_abs(tau: Array) -> list[float | None]:
    if tau.shape[0] == 0:
        return [None] * tau.shape[1]
    return [_opt(float(v)) for v in np.max(np.abs(tau), axis=0)]
