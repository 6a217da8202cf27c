"""Closed-loop simulation of leader, virtual manipulator and follower.

Two modes share one evaluation of the three laws (:func:`evaluate_loop`):

``continuous``
    The whole loop is one ODE in ``y = (q_m, dq_m, q_v, z, q, dq)``, integrated by an
    adaptive ``solve_ivp`` method at tight tolerance and restarted at every time the
    desired acceleration jumps. Outputs are sampled at ``sample_rate_hz``.
``sampled``
    Both controllers are evaluated at the sample instants; torques are held (ZOH); the
    virtual manipulator's state is advanced by forward Euler of (10)-(11), as a
    discrete-time implementation would; the arms are integrated by RK4 with
    ``plant_substeps`` steps per sample.

A run that reaches a singular configuration or diverges stops, keeps its data up to
there and says which arm, when and why.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import functools
import platform
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from scipy.integrate import solve_ivp

from armsync.config import Scenario
from armsync.control.follower import FollowerOutput, follower_torque
from armsync.control.leader import leader_torque
from armsync.control.virtual import VirtualOutput, virtual_manipulator
from armsync.models.base import ArmModel, Array
from armsync.opspace import joint_acceleration
from armsync.result import SIGNALS, ArmName, Failure, Result, Status, empty_signals

#: ``progress(t)`` is told the simulated time reached [s], at most ~200 times a run.
Progress = Callable[[float], None]


class _Ticker:
    """Calls ``progress(t)`` when ``t`` has advanced by 0.5 % of ``t_end`` (or at the end)."""

    def __init__(self, progress: Progress | None, t_end: float) -> None:
        self.progress, self.step, self.next = progress, 0.005 * t_end, 0.0

    def __call__(self, t: float) -> None:
        if self.progress is not None and t >= self.next:
            self.next = t + self.step
            self.progress(t)


class LoopEval(NamedTuple):
    """All three laws evaluated at one instant."""

    x_d: Array
    dx_d: Array
    tau_m: Array
    virtual: VirtualOutput
    follower: FollowerOutput


def split_state(y: Array, n: int) -> tuple[Array, Array, Array, Array, Array, Array]:
    """Split ``y`` into ``(q_m, dq_m, q_v, z, q, dq)``."""
    return y[0:n], y[n:2 * n], y[2 * n:3 * n], y[3 * n:4 * n], y[4 * n:5 * n], y[5 * n:6 * n]


def initial_state(sc: Scenario) -> Array:
    """``y(0)``: inverse kinematics of the initial positions (elbow branch of each arm)."""
    ini = sc.initial
    n = sc.leader.n
    q_m0 = sc.leader.inverse_kinematics(np.asarray(ini.x_m))
    q_v0 = sc.leader.inverse_kinematics(np.asarray(ini.x_v))
    q0 = sc.follower.inverse_kinematics(np.asarray(ini.x))
    zeros = np.zeros(n)
    return np.concatenate([q_m0, zeros, q_v0, np.asarray(ini.z), q0, zeros])


def evaluate_loop(sc: Scenario, t: float, y: Array, phase: int | None = None) -> LoopEval:
    """Evaluate the leader tracker, the virtual manipulator and the follower law at ``t``.

    The virtual manipulator is given only ``x_m = d_m(q_m)``; the follower gets its own
    ``(q, dq)`` and the virtual manipulator's outputs.
    """
    q_m, dq_m, q_v, z, q, dq = split_state(y, sc.leader.n)
    x_d, dx_d, ddx_d = sc.path(t, phase)
    tau_m = leader_torque(sc.leader, sc.leader_control, q_m, dq_m, x_d, dx_d, ddx_d)
    x_m = sc.leader.fk(q_m)  # only the measured joint positions reach the follower side
    vm = virtual_manipulator(sc.leader, sc.virtual, q_v, z, x_m)
    law = sc.follower_control.law
    v_ff = (None if law == "paper" else vm.dx_v if law == "virtual-ff"
            else sc.leader.jacobian(q_m) @ dq_m)  # oracle-ff: the true leader velocity
    fo = follower_torque(sc.follower, sc.follower_control, sc.virtual, q, dq,
                         vm.x_v, vm.dx_v, vm.e_v, z, v_ff)
    return LoopEval(x_d, dx_d, tau_m, vm, fo)


def closed_loop_rhs(sc: Scenario, t: float, y: Array, phase: int | None = None) -> Array:
    """Right-hand side ``dy/dt`` of the continuous closed loop."""
    q_m, dq_m, _, _, q, dq = split_state(y, sc.leader.n)
    ev = evaluate_loop(sc, t, y, phase)
    ddq_m = joint_acceleration(sc.leader, q_m, dq_m, ev.tau_m)
    ddq = joint_acceleration(sc.follower, q, dq, ev.follower.tau)
    return np.concatenate([dq_m, ddq_m, ev.virtual.dq_v, ev.virtual.dz, dq, ddq])


def _record(sc: Scenario, signals: dict[str, Array], k: int, y: Array, ev: LoopEval) -> None:
    n = sc.leader.n
    q_m, dq_m, q_v, z, q, dq = split_state(y, n)
    vm, fo = ev.virtual, ev.follower
    row = {
        "x_d": ev.x_d, "dx_d": ev.dx_d, "x_m": sc.leader.fk(q_m),
        "dx_m": sc.leader.jacobian(q_m) @ dq_m, "x_v": vm.x_v, "dx_v": vm.dx_v,
        "x": fo.x, "dx": fo.dx, "e_v": vm.e_v, "z": z, "e": fo.e, "s": fo.s,
        "q_m": q_m, "dq_m": dq_m, "q_v": q_v, "q": q, "dq": dq,
        "tau_m": ev.tau_m, "tau": fo.tau,
    }
    for name, value in row.items():
        signals[name][k] = value


def _arms(sc: Scenario) -> tuple[tuple[ArmName, ArmModel, int], ...]:
    """Each arm with the model whose singularities matter and the offset of its q in y."""
    n = sc.leader.n
    return (("leader", sc.leader, 0), ("virtual", sc.leader, 2 * n),
            ("follower", sc.follower, 4 * n))


def _status_of(failure: Failure | None) -> Status:
    if failure is None:
        return "ok"
    return "singular" if failure.reason.startswith("singular") else "diverged"


#: Distributions whose versions a result records (those installed; read from metadata).
RECORDED_PACKAGES = ("numpy", "scipy", "matplotlib", "numba", "pin", "example-robot-data",
                     "mujoco", "dask", "pyarrow")


@functools.cache
def _installed_versions(extra: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    from importlib.metadata import PackageNotFoundError, version

    from armsync import __version__

    out = [("armsync", __version__), ("python", platform.python_version())]
    for name in (*RECORDED_PACKAGES, *extra):
        try:
            out.append((name, version(name)))
        except PackageNotFoundError:
            continue
    return tuple(out)


def installed_versions(extra: tuple[str, ...] = ()) -> dict[str, str]:
    """Versions of armsync, Python, :data:`RECORDED_PACKAGES` and ``extra`` where installed.

    Read from the package metadata once a process (about 8 ms).
    """
    return dict(_installed_versions(extra))


def _versions() -> dict[str, str]:
    return installed_versions()


def sample_times(sc: Scenario) -> Array:
    """The output (and controller) sample instants ``k / rate``, ``k = 0 .. N-1``."""
    return np.arange(sc.simulation.n_samples) / sc.simulation.sample_rate_hz


def _events(sc: Scenario) -> list[Callable[[float, Array], float]]:
    thr = sc.simulation.singular_threshold
    bound = sc.simulation.divergence_bound
    n = sc.leader.n
    events: list[Callable[[float, Array], float]] = []
    for _, model, off in _arms(sc):
        def singular(t: float, y: Array, model: ArmModel = model, off: int = off) -> float:
            return model.singularity_measure(y[off:off + n]) - thr
        singular.terminal = True  # type: ignore[attr-defined]
        events.append(singular)

    def divergence(t: float, y: Array) -> float:
        return bound - float(np.max(np.abs(y)))
    divergence.terminal = True  # type: ignore[attr-defined]
    events.append(divergence)
    return events


def _rhs_for(sc: Scenario, compiled: Any, phase: int, tick: _Ticker
             ) -> Callable[[float, Array], Array]:
    """The right-hand side on one path segment: compiled kernel or numpy."""
    if compiled is not None:
        kern, PL, PF, PC = compiled

        def fun(t: float, y: Array) -> Array:
            return kern.rhs(t, y, phase, PL, PF, PC)
    else:
        def fun(t: float, y: Array) -> Array:
            return closed_loop_rhs(sc, t, y, phase)
    if tick.progress is None:
        return fun  # nothing added to the right-hand side without a progress callback

    def with_progress(t: float, y: Array) -> Array:
        tick(t)
        return fun(t, y)
    return with_progress


def _compiled_loop(sc: Scenario) -> Any:
    """The numba kernels and packed parameters when the backend resolves to numba."""
    from armsync.controller import resolve_backend

    if resolve_backend(sc, sc.simulation.backend) != "numba":
        return None
    from armsync.fast import planar2_kernels as K
    from armsync.fast.pack import pack_follower, pack_leader, pack_plant

    return K, pack_leader(sc), pack_follower(sc), pack_plant(sc)


def _continuous(sc: Scenario, signals: dict[str, Array], tick: _Ticker
                ) -> tuple[int, Failure | None]:
    """Integrate the continuous loop; returns the number of samples filled and the failure."""
    st = sc.simulation
    grid = sample_times(sc)
    cuts = [b for b in sc.path.breakpoints if 0.0 < b < st.t_end]
    edges = [0.0, *cuts, st.t_end]
    y = initial_state(sc)
    events = _events(sc)
    filled = 0
    compiled = _compiled_loop(sc)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        phase = sc.path.phase_at(0.5 * (a + b))
        lo = filled
        hi = int(np.searchsorted(grid, b, side="right"))
        t_eval = np.union1d(grid[lo:hi], [b])
        sol = solve_ivp(_rhs_for(sc, compiled, phase, tick), (a, b), y, method=st.method,
                        t_eval=t_eval, rtol=st.rtol, atol=st.atol, events=events)
        # sol.t holds the grid points reached (up to an event) and possibly b off-grid
        n_new = min(int(np.searchsorted(sol.t, grid[hi - 1], side="right")) if hi > lo else 0,
                    hi - lo)
        if compiled is not None:
            kern, PL, PF, _ = compiled
            rows = np.empty((n_new, 38))
            for j in range(n_new):
                kern.signals_at(float(grid[lo + j]), sol.y[:, j], PL, PF, rows[j])
            for i, name in enumerate(SIGNALS):
                signals[name][lo:lo + n_new] = rows[:, 2 * i:2 * i + 2]
        else:
            for j in range(n_new):
                k = lo + j
                yk = sol.y[:, j]
                _record(sc, signals, k, yk, evaluate_loop(sc, float(grid[k]), yk))
        filled = lo + n_new
        if sol.status == 1:  # a terminal event fired
            t_ev = next(float(te[0]) for te in sol.t_events if te.size)
            y_ev = next(ye[0] for ye in sol.y_events if ye.size)
            failure = _event_failure(sc, t_ev, y_ev, sol)
            return filled, failure
        if sol.status < 0:
            return filled, Failure(_worst_arm(sc, sol.y[:, -1]), float(sol.t[-1]) if sol.t.size
                                   else a, f"integrator failed: {sol.message}")
        y = sol.y[:, -1]
    return filled, None


def _event_failure(sc: Scenario, t: float, y: Array, sol: object) -> Failure:
    """Failure record for the event that stopped the integration."""
    t_events = sol.t_events  # type: ignore[attr-defined]
    names = [arm for arm, _, _ in _arms(sc)]
    for i, te in enumerate(t_events[:3]):
        if te.size:
            model = _arms(sc)[i][1]
            off = _arms(sc)[i][2]
            m = model.singularity_measure(y[off:off + sc.leader.n])
            return Failure(names[i], t, f"singular configuration: singularity measure "
                                        f"fell to {m:.3g} (threshold "
                                        f"{sc.simulation.singular_threshold:g})")
    return Failure(_worst_arm(sc, y), t, f"state reached the divergence bound "
                                         f"{sc.simulation.divergence_bound:g}")


def _worst_arm(sc: Scenario, y: Array) -> ArmName:
    """The arm whose state block is largest (or non-finite)."""
    n = sc.leader.n
    sizes = []
    for arm, _, off in _arms(sc):
        block = y[off:off + 2 * n]
        sizes.append((np.inf if not np.all(np.isfinite(block)) else float(np.max(np.abs(block))),
                      arm))
    return max(sizes)[1]


def _plant_rhs(sc: Scenario, w: Array, tau_m: Array, tau: Array) -> Array:
    """Arms only, ``w = (q_m, dq_m, q, dq)``, with held torques."""
    n = sc.leader.n
    q_m, dq_m, q, dq = w[0:n], w[n:2 * n], w[2 * n:3 * n], w[3 * n:4 * n]
    return np.concatenate([dq_m, joint_acceleration(sc.leader, q_m, dq_m, tau_m),
                           dq, joint_acceleration(sc.follower, q, dq, tau)])


def _check_block(sc: Scenario, arm: ArmName, model: ArmModel, t: float, block: Array
                 ) -> Failure | None:
    """Failure of one arm's block ``(q, dq)`` (``(q_v, z)`` for the virtual one), if any."""
    n = sc.leader.n
    if not np.all(np.isfinite(block)):
        return Failure(arm, t, "non-finite state")
    if np.max(np.abs(block)) > sc.simulation.divergence_bound:
        return Failure(arm, t, f"state beyond the divergence bound "
                               f"{sc.simulation.divergence_bound:g}")
    measure = model.singularity_measure(block[:n])
    if measure < sc.simulation.singular_threshold:
        return Failure(arm, t, f"singular configuration: singularity measure "
                               f"{measure:.3g} < {sc.simulation.singular_threshold:g}")
    return None


def _sampled(sc: Scenario, signals: dict[str, Array], tick: _Ticker
             ) -> tuple[int, Failure | None]:
    """Sampled-data loop driving :class:`~armsync.controller.SyncController`.

    Returns the number of samples filled and the failure, if any.
    """
    from armsync.controller import SyncController, resolve_backend

    backend = resolve_backend(sc, sc.simulation.backend)
    if sc.realistic:
        return _sampled_hardware(sc, signals, tick=tick)
    if backend == "numba":
        return _sampled_compiled(sc, signals)
    st = sc.simulation
    n = sc.leader.n
    grid = sample_times(sc)
    y = initial_state(sc)
    ctrl = SyncController(sc, backend)
    w = np.concatenate([y[0:2 * n], y[4 * n:6 * n]])
    for k, t in enumerate(grid):
        t = float(t)
        tick(t)
        q_m, dq_m, q, dq = w[0:n], w[n:2 * n], w[2 * n:3 * n], w[3 * n:4 * n]
        failure = (_check_block(sc, "leader", sc.leader, t, w[0:2 * n])
                   or _check_block(sc, "follower", sc.follower, t, w[2 * n:4 * n]))
        if failure is not None:
            return k, failure
        x_d, dx_d, ddx_d = sc.path(t)
        tau_m = leader_torque(sc.leader, sc.leader_control, q_m, dq_m, x_d, dx_d, ddx_d)
        dx_m = sc.leader.jacobian(q_m) @ dq_m
        tau = ctrl._step(t, q_m, q, dq, dx_m).copy()
        failure = _check_block(sc, "virtual", sc.leader, t,
                               np.concatenate([ctrl.q_v, ctrl.z]))
        if failure is not None:
            return k, failure
        last = ctrl.last
        row = {"x_d": x_d, "dx_d": dx_d, "x_m": last["x_m"], "dx_m": dx_m,
               "x_v": last["x_v"], "dx_v": last["dx_v"], "x": last["x"], "dx": last["dx"],
               "e_v": last["e_v"], "z": last["z"], "e": last["e"], "s": last["s"],
               "q_m": q_m, "dq_m": dq_m, "q_v": ctrl.q_v, "q": q, "dq": dq,
               "tau_m": tau_m, "tau": tau}
        for name, value in row.items():
            signals[name][k] = value
        if k == grid.size - 1:
            break
        h = (float(grid[k + 1]) - t) / st.plant_substeps
        for _ in range(st.plant_substeps):  # RK4 with the torques held (ZOH)
            k1 = _plant_rhs(sc, w, tau_m, tau)
            k2 = _plant_rhs(sc, w + 0.5 * h * k1, tau_m, tau)
            k3 = _plant_rhs(sc, w + 0.5 * h * k2, tau_m, tau)
            k4 = _plant_rhs(sc, w + h * k3, tau_m, tau)
            w = w + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return grid.size, None


#: Extra signals of runs with hardware effects (measured values and commands).
HARDWARE_SIGNALS = ("q_m_meas", "dq_m_meas", "q_meas", "dq_meas", "tau_m_cmd", "tau_cmd")


def _sampled_hardware(sc: Scenario, signals: dict[str, Array],
                      hardware: dict[str, Any] | None = None, tick: _Ticker | None = None
                      ) -> tuple[int, Failure | None]:
    """The sampled-data loop with a plant backend, sensors and actuators in between.

    Per controller sample ``t_k``: each controller reads the newest sensor sample that
    has arrived (delay, drops); the leader tracker and
    :class:`~armsync.controller.SyncController` compute commands at the (jittered)
    update time; the actuators saturate and rate-limit them; the plants are advanced to
    ``t_{k+1}`` in sensor periods (``sensors.rate_hz``, a multiple of the controller
    rate), the sensors sampling the true state at the end of each, with the previous
    torques held until the jittered update.
    With an ODE plant and ideal sensors and actuators this is the standard loop exactly.
    """
    from armsync.control.estimators import Estimator, bandwidth_of
    from armsync.control.follower import reference_follower_torque
    from armsync.controller import NonFiniteCommand, SyncController
    from armsync.hardware import Actuator, JointSensor
    from armsync.plants import PlantInstability, make_plant

    st, hw = sc.simulation, sc.plant
    n = sc.leader.n
    grid = sample_times(sc)
    y = initial_state(sc)
    rng = np.random.default_rng(sc.sensors.seed)
    plants = {arm: make_plant(model, y[off:off + n], y[off + n:off + 2 * n], backend=hw.backend,
                              timestep=hw.timestep, integrator=hw.integrator,
                              substeps=st.plant_substeps, name=arm)
              for arm, model, off in (("leader", sc.leader, 0), ("follower", sc.follower, 4 * n))}
    sf = sc.safety
    sensors = {arm: JointSensor(sc.sensors, n, rng) for arm in plants}
    acts = {arm: Actuator(sc.actuators, n) for arm in plants}
    ctrl = SyncController(sc)
    for name in HARDWARE_SIGNALS:
        signals.setdefault(name, np.full((grid.size, n), np.nan))
    signals.setdefault("cond_J", np.full((grid.size, 1), np.nan))
    last_leader_t: float | None = None
    dls_steps = 0
    source = sc.follower_control.velocity_source
    est = None if source == "virtual-manipulator" else Estimator(
        source, bandwidth_of(sc.virtual.L2), sc.leader.fk(y[0:n]))  # type: ignore[arg-type]
    x_link = sc.leader.fk(y[0:n])
    held: dict[str, Array] = {arm: np.zeros(n) for arm in plants}
    over = int(round((sc.sensors.rate_hz or st.sample_rate_hz) / st.sample_rate_hz))
    for arm, plant in plants.items():  # the first samples, at t = 0
        sensors[arm].sample(0.0, plant.q, plant.dq)
    filled, failure = grid.size, None
    tick = tick or _Ticker(None, st.t_end)
    for k, t in enumerate(grid):
        t = float(t)
        tick(t)
        pm, pf = plants["leader"], plants["follower"]
        failure = (_check_block(sc, "leader", sc.leader, t, np.concatenate([pm.q, pm.dq]))
                   or _check_block(sc, "follower", sc.follower, t, np.concatenate([pf.q, pf.dq])))
        if failure is not None:
            filled = k
            break
        meas_m, meas_f = sensors["leader"].read(t), sensors["follower"].read(t)
        if meas_m is None or meas_f is None:  # before the first sample arrives: as at rest
            meas_m = meas_m or (sensors["leader"].quantize(y[0:n]), np.zeros(n))
            meas_f = meas_f or (sensors["follower"].quantize(y[4 * n:5 * n]), np.zeros(n))
        t_u = t + (rng.uniform(0.0, sc.sensors.jitter_s) if sc.sensors.jitter_s else 0.0)
        x_d, dx_d, ddx_d = sc.path(t_u)
        tau_m_cmd = leader_torque(sc.leader, sc.leader_control, meas_m[0], meas_m[1], x_d, dx_d,
                                  ddx_d)
        dx_m = sc.leader.jacobian(pm.q) @ pm.dq  # true: only the oracle-ff law uses it
        t_lead = sensors["leader"].latest_time
        fresh = t_lead is None or t_lead != last_leader_t  # a new leader sample arrived
        last_leader_t = t_lead
        link: Array | None = meas_m[0] if fresh else None  # the follower side's leader sample
        if any(a <= t < b for a, b in sf.fault_leader_gap_s):  # injected: nothing arrives
            link = None
        elif any(abs(t - tn) < 0.5 * st.dt for tn in sf.fault_leader_nan_s):  # injected NaN
            link = np.full(n, np.nan)
        if est is not None:  # another leader-velocity source instead of the virtual one
            if link is not None and bool(np.all(np.isfinite(link))):
                x_link = sc.leader.fk(link)
            x_ref, v_ref, a_ref = est.update(t_u, x_link, dx_m)
            fo = reference_follower_torque(sc.follower, sc.follower_control, meas_f[0],
                                           meas_f[1], x_ref, v_ref, a_ref)
            tau_cmd = fo.tau
            est_row = {"x_v": x_ref, "dx_v": v_ref, "e_v": x_ref - sc.leader.fk(pm.q),
                       "z": np.zeros(n), "e": fo.e, "s": fo.s}
        else:
            try:
                tau_cmd = ctrl.command(t_u, link, meas_f[0], meas_f[1], dx_m).copy()
            except NonFiniteCommand as exc:
                filled, failure = k, Failure("follower", t, f"non-finite command: {exc}")
                break
        s_vals = np.linalg.svd(sc.follower.jacobian(meas_f[0]), compute_uv=False)
        signals["cond_J"][k, 0] = s_vals[0] / s_vals[-1] if s_vals[-1] > 0 else np.inf
        dls_steps += bool(s_vals[-1] < sc.safety.dls_threshold)
        failure = None if est is not None else _check_block(
            sc, "virtual", sc.leader, t, np.concatenate([ctrl.q_v, ctrl.z]))
        if failure is not None:
            filled = k
            break
        h = (float(grid[k + 1]) - t) if k < grid.size - 1 else st.dt
        applied = {"leader": acts["leader"].apply(tau_m_cmd, h),
                   "follower": acts["follower"].apply(tau_cmd, h)}
        last = ctrl.last
        row = {"x_d": x_d, "dx_d": dx_d, "x_m": sc.leader.fk(pm.q), "dx_m": dx_m,
               "x_v": last["x_v"], "dx_v": last["dx_v"], "x": sc.follower.fk(pf.q),
               "dx": sc.follower.jacobian(pf.q) @ pf.dq, "e_v": last["e_v"], "z": last["z"],
               "e": last["e"], "s": last["s"], "q_m": pm.q, "dq_m": pm.dq, "q_v": ctrl.q_v,
               "q": pf.q, "dq": pf.dq, "tau_m": applied["leader"], "tau": applied["follower"],
               "q_m_meas": meas_m[0], "dq_m_meas": meas_m[1], "q_meas": meas_f[0],
               "dq_meas": meas_f[1], "tau_m_cmd": tau_m_cmd, "tau_cmd": tau_cmd}
        if est is not None:
            row.update(est_row)
            row["q_v"] = np.full(n, np.nan)
        for name, value in row.items():
            signals[name][k] = value
        if k == grid.size - 1:
            break
        lag = t_u - t
        h_s = h / over  # sensor period; the jitter (< h_s) falls in its first chunk
        try:
            for j in range(over):
                for arm, plant in plants.items():
                    if j == 0 and lag > 0:
                        plant.step(held[arm], lag)
                    plant.step(applied[arm], h_s - (lag if j == 0 else 0.0))
                    held[arm] = applied[arm]
                t_s = float(grid[k + 1]) if j == over - 1 else t + (j + 1) * h_s
                for arm, plant in plants.items():
                    sensors[arm].sample(t_s, plant.q, plant.dq)
        except PlantInstability as exc:
            arm_name: ArmName = "leader" if exc.arm == "leader" else "follower"
            filled, failure = k + 1, Failure(arm_name, float(grid[k + 1]), str(exc))
            break
    if hardware is not None:
        hardware.update({
            "saturated_fraction": {arm: a.saturated / max(a.updates, 1) for arm, a in acts.items()},
            "dropped_fraction": {arm: s.dropped / max(s.samples, 1) for arm, s in sensors.items()},
            "leader_samples_missed": ctrl.leader_samples_missed,
            "events": list(ctrl.events),
            "dls_active_fraction": dls_steps / max(filled, 1),
            "max_condition_number": float(np.nanmax(signals["cond_J"][:max(filled, 1)])),
        })
    return filled, failure


_FAIL_REASONS = {1: "non-finite state", 2: "state beyond the divergence bound",
                 3: "singular configuration: |sin q2| below the threshold"}
_ARM_NAMES: tuple[ArmName, ...] = ("leader", "virtual", "follower")


def _unpack_rows(rows: Array, signals: dict[str, Array], filled: int) -> None:
    from armsync.result import SIGNALS

    for i, name in enumerate(SIGNALS):
        signals[name][:filled] = rows[:filled, 2 * i:2 * i + 2]


def _sampled_compiled(sc: Scenario, signals: dict[str, Array]) -> tuple[int, Failure | None]:
    """The same loop as :func:`_sampled`, compiled: numba kernels end to end."""
    from armsync.controller import SyncController
    from armsync.fast import planar2_kernels as K
    from armsync.fast.pack import pack_leader, pack_plant

    st = sc.simulation
    grid = sample_times(sc)
    y = initial_state(sc)
    ctrl = SyncController(sc, "numba")  # its compiled step is what the loop calls
    w = np.concatenate([y[0:4], y[8:12]])
    rows = np.full((grid.size, 38), np.nan)
    filled, code, arm = K.sampled_loop(pack_leader(sc), ctrl._PF, pack_plant(sc), ctrl._S, w,
                                       grid, st.plant_substeps, st.singular_threshold,
                                       st.divergence_bound, rows)
    _unpack_rows(rows, signals, filled)
    if code == 0:
        return filled, None
    return filled, Failure(_ARM_NAMES[arm], float(grid[filled]), _FAIL_REASONS[code])


def simulate(sc: Scenario, progress: Progress | None = None) -> Result:
    """Run ``sc`` in its configured mode and return the sampled result.

    ``progress(t)``, if given, is called with the simulated time reached, about 200 times
    a run (the compiled sampled loop reports only its end).
    """
    n_samples = sc.simulation.n_samples
    signals = empty_signals(n_samples, sc.leader.n)
    start = time.perf_counter()
    hardware: dict[str, Any] = {}
    tick = _Ticker(progress, sc.simulation.t_end)
    with np.errstate(all="ignore"):
        if sc.simulation.mode == "continuous":
            filled, failure = _continuous(sc, signals, tick)
        elif sc.realistic:
            filled, failure = _sampled_hardware(sc, signals, hardware, tick)
        else:
            filled, failure = _sampled(sc, signals, tick)
    if progress is not None:
        progress(float(sample_times(sc)[max(filled - 1, 0)]))
    wall = time.perf_counter() - start
    result = Result(sc, sample_times(sc), signals, _status_of(failure), failure, wall,
                    _versions(), hardware)
    return result.truncated(filled) if filled < n_samples else result
