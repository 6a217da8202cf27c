"""The continuous engine: the whole closed loop as one ODE, integrated by ``solve_ivp``.

``y = (q_m, dq_m, q_v, z, q, dq)`` is integrated by an adaptive method at tight
tolerance and restarted at every time the desired acceleration jumps. Outputs are
sampled at ``sample_rate_hz``. The right-hand side is the composed loop of
:mod:`armsync.loop.compose`, compiled for two-link arms.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from armsync.config.scenario import Scenario
from armsync.engines.params import LoopArgs, loop_args
from armsync.engines.progress import Ticker
from armsync.errors import Interrupted
from armsync.fast.bound import bound_entry
from armsync.fast.family import python_loop
from armsync.loop.state import arms, initial_state, rows_to_signals, sample_times, worst_arm
from armsync.models.base import ArmModel, Array
from armsync.results.result import SIGNALS, Failure, row_width

Event = Callable[[float, Array], float]


def _events(sc: Scenario) -> list[Event]:
    thr = sc.simulation.singular_threshold
    bound = sc.simulation.divergence_bound
    events: list[Event] = []
    for _, model, off in arms(sc):
        def singular(t: float, y: Array, model: ArmModel = model, off: int = off) -> float:
            return model.singularity_measure(y[off:off + model.n]) - thr
        singular.terminal = True  # type: ignore[attr-defined]
        events.append(singular)

    def divergence(t: float, y: Array) -> float:
        return bound - float(np.max(np.abs(y)))
    divergence.terminal = True  # type: ignore[attr-defined]
    events.append(divergence)
    return events


def _kernels(a: LoopArgs) -> tuple[Any, Any]:
    if a.compiled:  # the entry points bound once: no typing of the arm tuples per call
        fast, y0 = a.module, np.zeros(1)
        rhs = bound_entry(fast.rhs, 0.0, y0, 0, a.PL, a.PF, a.c_m, a.c, a.c_pm, a.c_p)
        signals_at = bound_entry(fast.signals_at, 0.0, y0, a.PL, a.PF, a.c_m, a.c,
                                 np.zeros((1, 1)))

        def compiled_rhs(t: float, y: Array, ph: int) -> Array:
            out: Array = rhs(float(t), np.ascontiguousarray(y, dtype=float), int(ph), a.PL,
                             a.PF, a.c_m, a.c, a.c_pm, a.c_p)
            return out

        def compiled_signals(t: float, y: Array, row: Array) -> None:
            signals_at(float(t), np.ascontiguousarray(y, dtype=float), a.PL, a.PF, a.c_m, a.c,
                       row)

        return compiled_rhs, compiled_signals
    L = python_loop(a.backend)
    return (lambda t, y, ph: L.rhs(t, y, ph, a.PL[0], a.PF[0], a.c_m, a.c, a.c_pm, a.c_p),
            lambda t, y, row: L.signals_at(t, y, a.PL[0], a.PF[0], a.c_m, a.c, row))


def _at_phase(rhs: Any, phase: int, t: float, y: Array) -> Array:
    return rhs(t, y, phase)


def _with_progress(fun: Callable[[float, Array], Array], tick: Ticker
                   ) -> Callable[[float, Array], Array]:
    if tick.progress is None:
        return fun  # nothing added to the right-hand side without a progress callback

    def with_progress(t: float, y: Array) -> Array:
        tick(t)
        return fun(t, y)
    return with_progress


def run(sc: Scenario, signals: dict[str, Array], tick: Ticker
        ) -> tuple[int, Failure | None, dict[str, Any]]:
    """Integrate the loop; returns the samples filled, the failure and no hardware data."""
    st = sc.simulation
    grid = sample_times(sc)
    cuts = [b for b in sc.path.breakpoints if 0.0 < b < st.t_end]
    edges = [0.0, *cuts, st.t_end]
    y = initial_state(sc)
    events = _events(sc)
    filled = 0
    rhs, signals_at = _kernels(loop_args(sc))
    rows = np.full((grid.size, len(SIGNALS), row_width(sc)), np.nan)
    failure: Failure | None = _bad_state(sc, 0.0, y)  # an event needs a crossing: check y(0)
    if failure is not None:
        edges = [0.0]  # nothing to integrate
    try:  # on Ctrl-C or SIGTERM the segments done so far are kept
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            phase = sc.path.phase_at(0.5 * (a + b))
            lo = filled
            hi = int(np.searchsorted(grid, b, side="right"))
            t_eval = np.union1d(grid[lo:hi], [b])
            fun = _with_progress(functools.partial(_at_phase, rhs, phase), tick)
            try:
                with np.errstate(all="ignore"):
                    sol = solve_ivp(fun, (a, b), y, method=st.method, t_eval=t_eval,
                                    rtol=st.rtol, atol=st.atol, events=events)
            except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                # e.g. infinite gains: the right-hand side overflows and the integrator's LU
                # refuses it; the samples before this segment are kept
                failure = Failure(worst_arm(sc, y), a, f"non-finite state: the integrator failed "
                                                       f"between t = {a:g} and {b:g} s ({exc})")
                break
            # sol.t holds the grid points reached (up to an event) and possibly b off-grid
            n_new = min(int(np.searchsorted(sol.t, grid[hi - 1], side="right")) if hi > lo else 0,
                        hi - lo)
            bad = next(((j, f) for j in range(n_new)
                        if (f := _bad_state(sc, float(grid[lo + j]), sol.y[:, j])) is not None),
                       None)
            if bad is not None:  # a NaN or a jump past the bound fires no event
                n_new, failure = bad
            for j in range(n_new):
                signals_at(float(grid[lo + j]), sol.y[:, j], rows[lo + j])
            filled = lo + n_new
            if failure is not None:
                break
            if sol.status == 1:  # a terminal event fired
                t_ev = next(float(te[0]) for te in sol.t_events if te.size)
                y_ev = next(ye[0] for ye in sol.y_events if ye.size)
                failure = _event_failure(sc, t_ev, y_ev, sol)
                break
            if sol.status < 0:
                failure = Failure(worst_arm(sc, sol.y[:, -1]), float(sol.t[-1]) if sol.t.size
                                  else a, f"integrator failed: {sol.message}")
                break
            y = sol.y[:, -1]
    except KeyboardInterrupt as exc:
        rows_to_signals(rows, signals, filled)
        raise Interrupted(exc, filled) from None
    rows_to_signals(rows, signals, filled)
    return filled, failure, {}


def _bad_state(sc: Scenario, t: float, y: Array) -> Failure | None:
    """The failure of a state that is not finite or beyond the divergence bound, if so."""
    if not np.all(np.isfinite(y)):
        return Failure(worst_arm(sc, y), t, "non-finite state")
    bound = sc.simulation.divergence_bound
    if float(np.max(np.abs(y))) > bound:
        return Failure(worst_arm(sc, y), t, f"state beyond the divergence bound {bound:g}")
    return None


def _event_failure(sc: Scenario, t: float, y: Array, sol: object) -> Failure:
    """Failure record for the event that stopped the integration."""
    t_events = sol.t_events  # type: ignore[attr-defined]
    for (arm, model, off), te in zip(arms(sc), t_events[:3], strict=True):
        if te.size:
            m = model.singularity_measure(y[off:off + model.n])
            return Failure(arm, t, f"singular configuration: singularity measure "
                                   f"fell to {m:.3g} (threshold "
                                   f"{sc.simulation.singular_threshold:g})")
    return Failure(worst_arm(sc, y), t, f"state reached the divergence bound "
                                        f"{sc.simulation.divergence_bound:g}")
