"""What the virtual manipulator buys: every leader-velocity source under sensing conditions.

Each run is the scenario with ``follower_control.velocity_source`` and ``[sensors]``
replaced (``dataclasses.replace``) and the same :func:`armsync.simulate`. The gains of
every source follow :func:`armsync.control.estimators.bandwidth_of` (equal bandwidth);
:func:`at_bandwidth` moves that bandwidth (``armsync compare --bandwidths``, issue 18):
:func:`frontier_jobs` and :func:`run_frontier` run each source at each bandwidth, for the
analysis of :mod:`armsync.analysis.frontier`.

Both keep each finished run (:class:`armsync.studies.finished.FinishedRuns`, given as ``kept``)
and run only the others (:func:`armsync.studies.jobs.run_rows`): the same command on the same
``--out`` resumes. Before any worker starts, :func:`armsync.studies.jobs.compile_first` compiles
(or loads) the kernels of :func:`variants_of` in the parent, saying so when numba's cache
misses them.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from armsync._version import __version__
from armsync.analysis.metrics import WINDOW_S, compute_metrics
from armsync.config.files import to_toml
from armsync.config.hardware import SensorSettings
from armsync.config.link import LinkSettings
from armsync.config.scenario import SOURCES, Scenario
from armsync.control.estimators import bandwidth_of
from armsync.engines.simulator import simulate
from armsync.errors import InputError
from armsync.results.result import Result
from armsync.studies.finished import FinishedRuns
from armsync.studies.jobs import run_rows

#: The sensing conditions of the comparison (name -> sensor settings without the seed;
#: the key ``"link"``: ``[link]`` settings instead). ``delay-*`` and ``jitter-0.5ms`` are
#: ``[sensors]`` (every encoder of both arms); ``link-*`` the leader -> follower link only.
CONDITIONS: dict[str, dict[str, Any]] = {
    "ideal": {},
    "quantized-2^14": {"counts_per_rev": 2**14},
    "noise-1e-5": {"noise_std": 1e-5},
    "noise-1e-4": {"noise_std": 1e-4},
    "drops-10%": {"drop_probability": 0.1},
    "delay-5ms": {"delay_s": 0.005},
    "quantized-2^12": {"counts_per_rev": 2**12},
    "quantized-2^16": {"counts_per_rev": 2**16},
    "noise-1e-3": {"noise_std": 1e-3},
    "drops-50%": {"drop_probability": 0.5},
    "delay-10ms": {"delay_s": 0.010},
    "delay-50ms": {"delay_s": 0.050},
    "delay-100ms": {"delay_s": 0.100},
    "jitter-0.5ms": {"jitter_s": 0.0005},
    "link-delay-10ms": {"link": {"delay_s": 0.010}},
    "link-delay-50ms": {"link": {"delay_s": 0.050}},
    "link-delay-100ms": {"link": {"delay_s": 0.100}},
    "link-jitter-5ms": {"link": {"jitter_s": 0.005}},
    "link-loss-10%": {"link": {"loss_probability": 0.1}},
}
#: Sources without a bandwidth to tune: run once per condition and seed.
BANDWIDTH_FREE = ("oracle", "finite-difference")
#: The columns of ``frontier.csv`` (those of a comparison, the bandwidth and peak |tau|).
FRONTIER_COLUMNS = ("source", "bandwidth_rad_s", "condition", "seed", "sync_rms_m",
                    "sync_peak_m", "velocity_rms_mps", "torque_peak_Nm", "torque_tv_Nm_per_s",
                    "status")
#: One run of a frontier: ``(source, bandwidth [rad/s] or None, condition, seed)``.
FrontierJob = tuple[str, float | None, str, int]
#: One run of a comparison: ``(source, condition, seed)``.
CompareJob = tuple[str, str, int]
#: The record of a comparison's directory, which makes it resumable (:func:`kept_runs`).
RECORD = "compare.json"
COLUMNS = ("source", "condition", "seed", "sync_rms_m", "sync_peak_m", "velocity_rms_mps",
           "torque_rms_Nm", "torque_tv_Nm_per_s", "status")


def settings_of(condition: str, seed: int = 0) -> tuple[SensorSettings, LinkSettings]:
    """The ``[sensors]`` and ``[link]`` settings of ``condition`` with ``seed``.

    The link's stream is ``seed + 1`` (:meth:`armsync.config.link.LinkSettings.seed_for`).
    """
    values = dict(CONDITIONS[condition])
    link = LinkSettings(**values.pop("link", {}))
    return SensorSettings(**values, seed=seed), link


def is_random(condition: str) -> bool:
    """Whether ``condition`` draws at random (its sensors' or its link's ``random``)."""
    sensors, link = settings_of(condition)
    return sensors.random or link.random


def seeds_of(condition: str, seeds: int) -> range:
    """The seeds ``condition`` runs with: ``range(seeds)``, or ``range(1)`` without randomness.

    A condition whose sensors and link draw nothing at random (:func:`is_random`) would
    repeat the same run for every seed, so it runs once, with seed 0.
    """
    return range(seeds) if is_random(condition) else range(1)


def check_conditions(conditions: Sequence[str]) -> None:
    """Raise :class:`InputError` for a condition that is not one of :data:`CONDITIONS`."""
    for c in conditions:
        if c not in CONDITIONS:
            raise InputError(f"condition: unknown {c!r}; known: {', '.join(CONDITIONS)}")


def check_choices(sources: Sequence[str], conditions: Sequence[str]) -> None:
    """Raise :class:`InputError` for an unknown or a repeated source or condition.

    A repeated name would run (and write) the same rows twice: it is refused, naming the
    option, rather than silently dropped.
    """
    for s in sources:
        if s not in SOURCES:
            raise InputError(f"--sources: unknown {s!r}; known: {', '.join(SOURCES)}")
    check_conditions(conditions)
    for option, names in (("--sources", sources), ("--conditions", conditions)):
        repeated = [n for i, n in enumerate(names) if n in names[:i]]
        if repeated:
            raise InputError(f"{option}: {repeated[0]!r} is given more than once; name each "
                             "once")


def check_window(sc: Scenario) -> None:
    """Raise :class:`InputError` when the run ends before the metric window begins."""
    if sc.simulation.t_end <= WINDOW_S[0]:
        raise InputError(f"simulation.t_end: {sc.simulation.t_end:g} s leaves the comparison's "
                         f"metric window [{WINDOW_S[0]:g}, {WINDOW_S[1]:g}] s empty; use > "
                         f"{WINDOW_S[0]:g} s")


def jobs_of(sc: Scenario, sources: Sequence[str], conditions: Sequence[str], seeds: int
            ) -> list[tuple[Scenario, str, str, int]]:
    """The runs of a comparison, in the order source x condition x seed.

    Raises
    ------
    InputError
        For an unknown or a repeated source or condition (:func:`check_choices`).
    """
    check_choices(sources, conditions)
    return [(sc, s, c, seed) for s in sources for c in conditions for seed in seeds_of(c, seeds)]


def at_bandwidth(sc: Scenario, bandwidth: float) -> Scenario:
    """``sc`` with every source's bandwidth ``bandwidth`` [rad/s], the damping ratio kept.

    With ``B0 = bandwidth_of(L2)`` (:func:`armsync.control.estimators.bandwidth_of`), ``L1``
    scales by ``B / B0`` and ``L2`` by ``(B / B0)^2``: the virtual manipulator's error
    dynamics ``s^2 + L1 s + L2`` keep their damping ratio, its natural frequency becomes
    ``B``, and every estimator, whose gain is ``bandwidth_of(L2)``, gets ``B``. The warning
    that ``L2 <= 1/4`` leaves Theorem 1 without a Lyapunov function is silenced here (the
    documentation states it for bandwidths below 0.5 rad/s).
    """
    if not bandwidth > 0 or not np.isfinite(bandwidth):
        raise InputError(f"--bandwidths: expected finite numbers > 0, got {bandwidth!r}")
    r = bandwidth / bandwidth_of(sc.virtual.L2)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="virtual.L2: smallest eigenvalue")
        gains = dataclasses.replace(sc.virtual, L1=r * sc.virtual.L1, L2=r * r * sc.virtual.L2)
    return dataclasses.replace(sc, virtual=gains, name=f"{sc.name}-B{bandwidth:g}")


def variant(sc: Scenario, source: str, condition: str, seed: int,
            bandwidth: float | None = None) -> Scenario:
    """``sc`` with the source, the condition's sensors and link and ``seed``, sampled mode.

    With ``bandwidth``, the source's gains are those of :func:`at_bandwidth`.
    """
    if bandwidth is not None:
        sc = at_bandwidth(sc, bandwidth)
    fc = dataclasses.replace(sc.follower_control, velocity_source=source, law="paper")
    sensors, link = settings_of(condition, seed)
    sim = dataclasses.replace(sc.simulation, mode="sampled")
    return dataclasses.replace(sc, follower_control=fc, sensors=sensors, link=link, simulation=sim,
                               name=f"{sc.name}-{source}-{condition}-{seed}")


def row_of(result: Result, source: str, condition: str, seed: int) -> dict[str, Any]:
    """One comparison row (window of the metrics; status of the run).

    ``torque_rms_Nm`` and ``torque_peak_Nm`` (largest |tau_i|) are over the window,
    ``torque_tv_Nm_per_s`` (sum over joints of |tau_k - tau_{k-1}|, per second) over the run.
    """
    t = result.t
    w = (t >= WINDOW_S[0]) & (t <= WINDOW_S[1])
    m = compute_metrics(result)["errors"]
    tau = result["tau"]
    dur = float(t[-1] - t[0]) if t.size > 1 else 1.0
    return {
        "source": source, "condition": condition, "seed": seed,
        "sync_rms_m": m["sync"]["position"]["rms"], "sync_peak_m": m["sync"]["position"]["peak"],
        "velocity_rms_mps": m["estimate"]["velocity"]["rms"],
        "torque_rms_Nm": float(np.sqrt(np.mean(np.sum(tau[w] ** 2, axis=1)))) if w.any()
        else None,
        "torque_peak_Nm": _peak(tau[w]),
        "torque_tv_Nm_per_s": float(np.sum(np.abs(np.diff(tau, axis=0)))) / dur,
        "status": result.status,
    }


def _peak(values: np.ndarray) -> float | None:
    """Largest finite ``|value|``, or None when there is none (a run stopped before)."""
    finite = np.abs(values[np.isfinite(values)])
    return float(finite.max()) if finite.size else None


def comparison_row(sc: Scenario, job: CompareJob) -> dict[str, Any]:
    """The ``comparison.csv`` row of one run ``(source, condition, seed)`` of ``sc``.

    A module-level function: the process pool calls it.
    """
    source, condition, seed = job
    return row_of(simulate(variant(sc, source, condition, seed)), source, condition, seed)


def compare(sc: Scenario, *, sources: Sequence[str] = SOURCES,
            conditions: Sequence[str] = tuple(CONDITIONS), seeds: int = 3,
            workers: int = 1, on_done: Callable[[], None] | None = None,
            kept: FinishedRuns | None = None) -> list[dict[str, Any]]:
    """All rows, in the order source x condition x seed (independent of ``workers``).

    A condition without randomness runs once, with seed 0 (:func:`seeds_of`).
    ``on_done()`` is called after each run (for a progress bar). With ``kept``, the runs
    it holds are not run again and each new one is kept as it finishes.
    """
    return run_rows(comparison_row, sc, compare_jobs(sc, sources, conditions, seeds),
                    workers=workers, on_done=on_done, kept=kept)


def compare_jobs(sc: Scenario, sources: Sequence[str], conditions: Sequence[str], seeds: int
                 ) -> list[CompareJob]:
    """The runs ``(source, condition, seed)`` of :func:`compare`, checked before any runs.

    Raises
    ------
    InputError
        For a repeated or unknown source or condition (:func:`jobs_of`), a run that ends
        before the metric window, or a variant the scenario refuses.
    """
    jobs = jobs_of(sc, sources, conditions, seeds)
    check_window(sc)
    for job in jobs[:1]:
        try:
            variant(*job)  # reject bad input before running
        except ValueError as exc:
            raise InputError(str(exc)) from None
    return [job[1:] for job in jobs]


def kept_runs(out: Path, sc: Scenario, jobs: Sequence[CompareJob] | Sequence[FrontierJob]
              ) -> FinishedRuns:
    """The finished runs of the comparison (or frontier) ``jobs`` of ``sc`` in ``out``.

    The record :data:`RECORD` holds the digest of the scenario (every field,
    :func:`armsync.config.files.to_toml`), the armsync version and the jobs: the same command
    resumes, another one is refused (:class:`armsync.studies.finished.FinishedRuns`).
    """
    return FinishedRuns(out, RECORD, {"scenario": to_toml(sc), "armsync": __version__}, jobs)


def variants_of(sc: Scenario, jobs: Iterable[CompareJob | FrontierJob]) -> list[Scenario]:
    """The scenario of each run of ``jobs`` (:func:`variant`; a frontier's with its bandwidth).

    Raises
    ------
    InputError
        For a variant the scenario refuses.
    """
    try:
        return [variant(sc, job[0], job[2], job[3], job[1]) if len(job) == 4
                else variant(sc, *job) for job in jobs]
    except ValueError as exc:
        raise InputError(str(exc)) from None


def medians(rows: Sequence[dict[str, Any]], column: str) -> dict[tuple[str, str], float]:
    """Median of ``column`` over seeds per (source, condition), ok runs only."""
    out: dict[tuple[str, str], float] = {}
    for key in {(r["source"], r["condition"]) for r in rows}:
        vals = [r[column] for r in rows if (r["source"], r["condition"]) == key
                and r["status"] == "ok" and r[column] is not None]
        out[key] = float(np.median(vals)) if vals else float("nan")
    return out


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Median RMS sync error [m] per source and condition; the best per condition in bold.

    Each condition's header gives its runs per source (``n = 1`` for one without
    randomness).
    """
    med = medians(rows, "sync_rms_m")
    sources = list(dict.fromkeys(r["source"] for r in rows))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    n = {c: len({r["seed"] for r in rows if r["condition"] == c}) for c in conditions}
    lines = ["| source | " + " | ".join(f"{c} (n = {n[c]})" for c in conditions) + " |",
             "|---" * (len(conditions) + 1) + "|"]
    best = {c: min(med[(s, c)] for s in sources) for c in conditions}
    for s in sources:
        cells = []
        for c in conditions:
            v = med[(s, c)]
            cell = f"{v:.4g}" if np.isfinite(v) else "failed"
            cells.append(f"**{cell}**" if v == best[c] else cell)
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def frontier_jobs(sources: Sequence[str], bandwidths: Sequence[float],
                  conditions: Sequence[str], seeds: int) -> list[FrontierJob]:
    """The runs of a frontier, in the order source x bandwidth x condition x seed.

    A source of :data:`BANDWIDTH_FREE` runs once (bandwidth None); the oracle, the
    reference of the torque limit of :func:`armsync.analysis.frontier.best_bandwidths`,
    is added when ``sources`` leaves it out. Seeds as in :func:`seeds_of`.

    Raises
    ------
    InputError
        For an unknown or a repeated source or condition, or a bandwidth that is not a
        finite number > 0.
    """
    check_choices(sources, conditions)
    for b in bandwidths:
        if not (b > 0 and np.isfinite(b)):
            raise InputError(f"--bandwidths: expected finite numbers > 0, got {b!r}")
    chosen = list(dict.fromkeys([*sources, "oracle"]))
    return [(s, b, c, seed) for s in chosen
            for b in ([None] if s in BANDWIDTH_FREE else list(dict.fromkeys(bandwidths)))
            for c in conditions for seed in seeds_of(c, seeds)]


def frontier_row(sc: Scenario, job: FrontierJob) -> dict[str, Any]:
    """The ``frontier.csv`` row of one run of :func:`frontier_jobs`.

    A module-level function: the process pool and Dask workers call it.
    """
    source, bandwidth, condition, seed = job
    row = row_of(simulate(variant(sc, source, condition, seed, bandwidth)), source, condition,
                 seed)
    return {**row, "bandwidth_rad_s": bandwidth}


def run_frontier(sc: Scenario, jobs: Sequence[FrontierJob], *, workers: int = 1,
                 scheduler: str | None = None, on_done: Callable[[], None] | None = None,
                 kept: FinishedRuns | None = None) -> list[dict[str, Any]]:
    """The rows of ``jobs``, in their order, on local processes or a Dask cluster.

    ``workers`` processes, or the Dask scheduler at ``scheduler``
    (:func:`armsync.studies.sweep_dask.dask_results`, as ``armsync sweep --scheduler`` does);
    the runs of ``kept`` are not run again (:func:`run_rows`).
    """
    check_window(sc)
    for source, bandwidth, condition, seed in jobs[:1]:
        try:
            variant(sc, source, condition, seed, bandwidth)  # reject bad input before running
        except ValueError as exc:
            raise InputError(str(exc)) from None
    return run_rows(frontier_row, sc, jobs, workers=workers, scheduler=scheduler,
                    on_done=on_done, kept=kept)
