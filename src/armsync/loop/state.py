"""The closed loop's state layout and recorded signals, declared once for every engine.

The continuous state is ``y = (q_m, dq_m, q_v, z, q, dq)`` (:data:`STATE_BLOCKS`); the
sampled engines keep the two plants' ``(q, dq)`` and the controller's record instead.
Every engine writes one row of :data:`armsync.results.result.SIGNALS` per sample through
:func:`write_signals`, whose parameters are those names in that order.
"""

from __future__ import annotations

import numpy as np
from numba.extending import overload, register_jitable

from armsync.config.redundancy import virtual_start
from armsync.config.scenario import Scenario
from armsync.linalg import put
from armsync.models.base import ArmModel, Array, coordinate_count
from armsync.recording.hold import gap_events, leader_arrays
from armsync.results.result import SIGNALS, ArmName, Failure, Status

#: Blocks of the continuous state ``y``, each of length ``n``, in order.
STATE_BLOCKS = ("q_m", "dq_m", "q_v", "z", "q", "dq")
#: Arms by the index the compiled loops report: 0 leader, 1 virtual, 2 follower.
ARM_NAMES: tuple[ArmName, ...] = ("leader", "virtual", "follower")
#: Failure code of an arm whose signed singularity measure (:func:`jacobian_det`) changed
#: sign between two consecutive samples: it passed through a singularity (:func:`crossed`).
#: (Codes 4 and 5 are the realistic loop's.)
CROSSED = 6
#: Failure codes of :func:`check_block` and :data:`CROSSED` (0: none).
FAIL_REASONS = {1: "non-finite state", 2: "state beyond the divergence bound",
                3: "singular configuration: singularity measure below the threshold",
                CROSSED: "singular configuration: the arm passed through a singularity "
                         "between two samples (det J changed sign)"}


@register_jitable
def split_state(y: Array, n_m: int, m: int, n: int
                ) -> tuple[Array, Array, Array, Array, Array, Array]:
    """The one layout of the loop's state: ``y = (q_m, dq_m, q_v, z, q, dq)`` (views).

    Blocks of sizes ``(n_m, n_m, n_m, m, n, n)``: the leader's joints, the coordinates,
    the follower's joints (:func:`state_sizes`).
    """
    a, b, c = n_m, 2 * n_m, 3 * n_m
    d = c + m
    return y[0:a], y[a:b], y[b:c], y[c:d], y[d:d + n], y[d + n:d + 2 * n]


@register_jitable
def write_signals(row: Array, x_d: Array, dx_d: Array, x_m: Array, dx_m: Array, x_v: Array,
                  dx_v: Array, x: Array, dx: Array, e_v: Array, z: Array, e: Array, s: Array,
                  q_m: Array, dq_m: Array, q_v: Array, q: Array, dq: Array, tau_m: Array,
                  tau: Array) -> None:
    """One sample of every signal into ``row`` (shape ``(len(SIGNALS), n)``), in order."""
    put(row[0], x_d)
    put(row[1], dx_d)
    put(row[2], x_m)
    put(row[3], dx_m)
    put(row[4], x_v)
    put(row[5], dx_v)
    put(row[6], x)
    put(row[7], dx)
    put(row[8], e_v)
    put(row[9], z)
    put(row[10], e)
    put(row[11], s)
    put(row[12], q_m)
    put(row[13], dq_m)
    put(row[14], q_v)
    put(row[15], q)
    put(row[16], dq)
    put(row[17], tau_m)
    put(row[18], tau)


@register_jitable
def check_block(q: Array, dq: Array, measure: float, thr: float, bound: float) -> int:
    """Failure code of one arm's ``(q, dq)`` (``(q_v, z)`` for the virtual one).

    0 ok, 1 non-finite, 2 beyond ``bound``, 3 singular (``measure < thr``).
    """
    for i in range(len(q)):  # (q_v, z) may differ in size: n_m and m
        if not np.isfinite(q[i]):
            return 1
    for i in range(len(dq)):
        if not np.isfinite(dq[i]):
            return 1
    for i in range(len(q)):
        if abs(q[i]) > bound:
            return 2
    for i in range(len(dq)):
        if abs(dq[i]) > bound:
            return 2
    if measure < thr:
        return 3
    return 0


def jacobian_det(J: Array) -> float:
    """``det J``: the signed singularity measure of a square Jacobian; 0 for a wide one.

    ``a1 a2 sin q2`` for the two-link arm: zero exactly at the singularities, of one sign
    on each side of them. A wide ``J`` (``n > m``: a redundant arm) has no sign to follow.
    """
    J = np.asarray(J, dtype=float)
    return float(np.linalg.det(J)) if J.shape[0] == J.shape[1] else 0.0


@overload(jacobian_det)
def _jacobian_det(J):  # noqa: ANN001, ANN202 - numba: tuples or arrays, LU with pivoting
    def impl(J):  # noqa: ANN001, ANN202
        m, n = len(J), len(J[0])
        if m != n:
            return 0.0
        if n == 2:
            return J[0][0] * J[1][1] - J[0][1] * J[1][0]
        A = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                A[i, j] = J[i][j]
        det = 1.0
        for k in range(n):
            p = k
            for i in range(k + 1, n):
                if abs(A[i, k]) > abs(A[p, k]):
                    p = i
            if A[p, k] == 0.0:
                return 0.0
            if p != k:
                for j in range(n):
                    A[k, j], A[p, j] = A[p, j], A[k, j]
                det = -det
            det *= A[k, k]
            for i in range(k + 1, n):
                f = A[i, k] / A[k, k]
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
        return det
    return impl


@register_jitable
def crossed(previous: float, now: float) -> bool:
    """Whether a signed singularity measure changed sign from one sample to the next.

    A sign change of ``det J`` between two consecutive samples means the arm passed
    through a singularity between them, though neither sample is near one (the check of
    :func:`check_block` sees samples only). ``previous = 0``: no sample before.
    """
    return previous * now < 0.0


def recorded(rows: Array) -> int:
    """Samples recorded in ``rows`` so far: the leading rows with ``x_d`` and ``tau`` set.

    For a loop stopped between samples (Ctrl-C): a row is written whole, first to last.
    """
    done = np.isfinite(rows[:, 0, 0]) & np.isfinite(rows[:, len(SIGNALS) - 1, 0])
    return len(done) if bool(done.all()) else int(np.argmin(done))


def rows_to_signals(rows: Array, signals: dict[str, Array], filled: int) -> None:
    """Copy the first ``filled`` rows of a ``(N, len(SIGNALS), w)`` array into ``signals``.

    Each signal takes its own width's leading components of the row
    (:func:`armsync.results.result.signal_width`).
    """
    for i, name in enumerate(SIGNALS):
        signals[name][:filled] = rows[:filled, i, :signals[name].shape[1]]


def state_sizes(sc: Scenario) -> tuple[int, int, int]:
    """``(n_m, m, n)``: the leader's joints, the coordinates, the follower's joints."""
    return sc.leader.n, coordinate_count(sc.leader), sc.follower.n


#: :func:`split_state` by the name the engines' Python code uses (one layout, one function).
split_sizes = split_state


def initial_state(sc: Scenario) -> Array:
    """``y(0)``: inverse kinematics of the initial positions (elbow branch of each arm).

    A recorded leader starts at the recording's first sample (at rest: ``dq_m = 0``).
    """
    ini = sc.initial
    q_m0 = (sc.leader.inverse_kinematics(np.asarray(ini.x_m)) if sc.recording is None
            else np.array(sc.recording.data.q[0]))
    q_v0 = virtual_start(sc, q_m0)
    q0 = sc.follower.inverse_kinematics(np.asarray(ini.x))
    return np.concatenate([q_m0, np.zeros(sc.leader.n), q_v0, np.asarray(ini.z, dtype=float),
                           q0, np.zeros(sc.follower.n)])


def leader_samples(sc: Scenario, grid: Array) -> tuple[Array, Array]:
    """``(rec, arrived)`` of a recorded leader on ``grid`` (:func:`leader_arrays`).

    Empty (``(3, 0, n)``, ``(0,)``) for a simulated leader.
    """
    if sc.recording is None:
        return np.zeros((3, 0, sc.leader.n)), np.zeros(0, dtype=bool)
    data = sc.recording.data
    return leader_arrays(data.t, data.q, grid)


def recording_events(sc: Scenario) -> dict[str, list[dict[str, object]]]:
    """``{"events": [...]}``: a recorded leader's gaps longer than the watchdog's timeout.

    Empty (``{}``) for a simulated leader or a recording without such gaps.
    """
    if sc.recording is None:
        return {}
    data = sc.recording.data
    events = gap_events(data.t, data.q, sc.safety.leader_timeout_s, sc.simulation.t_end)
    return {"events": events} if events else {}


def needs_watchdog(sc: Scenario) -> bool:
    """Whether a recorded leader needs the realistic engine's watchdog and safe mode.

    It does with missing samples (NaN rows) and with a gap between valid samples longer
    than ``safety.leader_timeout_s`` (:func:`recording_events`): over the gap the held
    sample goes stale, as a real receiver's would, and the watchdog stops the follower.
    """
    if sc.recording is None:
        return False
    return sc.recording.data.missing > 0 or bool(recording_events(sc))


def arms(sc: Scenario) -> tuple[tuple[ArmName, ArmModel, int], ...]:
    """Each arm with the model whose singularities matter and the offset of its q in y."""
    n_m, m, _ = state_sizes(sc)
    return (("leader", sc.leader, 0), ("virtual", sc.leader, 2 * n_m),
            ("follower", sc.follower, 3 * n_m + m))


def sample_times(sc: Scenario) -> Array:
    """The output (and controller) sample instants ``k / rate``, ``k = 0 .. N-1``."""
    return np.arange(sc.simulation.n_samples) / sc.simulation.sample_rate_hz


def status_of(failure: Failure | None) -> Status:
    """``"ok"``, ``"singular"`` or ``"diverged"`` for a run's failure.

    (``"interrupted"`` is :func:`armsync.engines.simulator.simulate`'s, on Ctrl-C or SIGTERM.)
    """
    if failure is None:
        return "ok"
    return "singular" if failure.reason.startswith("singular") else "diverged"


def failure_of(sc: Scenario, code: int, arm: int, t: float) -> Failure:
    """The failure record of a compiled loop's ``(code, arm)`` at ``t``."""
    reason = FAIL_REASONS[code]
    if code == 2:
        reason = f"{reason} {sc.simulation.divergence_bound:g}"
    elif code == 3:
        reason = (f"singular configuration: singularity measure below "
                  f"{sc.simulation.singular_threshold:g}")
    return Failure(ARM_NAMES[arm], t, reason)


def worst_arm(sc: Scenario, y: Array) -> ArmName:
    """The arm whose state block is largest (or non-finite)."""
    n = sc.leader.n
    sizes = []
    for arm, _, off in arms(sc):
        block = y[off:off + 2 * n]
        sizes.append((np.inf if not np.all(np.isfinite(block)) else float(np.max(np.abs(block))),
                      arm))
    return max(sizes)[1]
