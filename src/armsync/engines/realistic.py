"""The realistic engine: sensors, a link, actuators and a plant backend around the laws.

Per controller sample ``t_k``: each controller reads the newest sensor sample that has
arrived (delay, drops); the leader tracker and the follower's command (the virtual
manipulator behind the safety layer, or another leader-velocity source) are computed at
the (jittered) update time; the drives saturate and rate-limit them; the plants (the
model's ODE or MuJoCo) are advanced to ``t_{k+1}`` in sensor periods, the sensors
sampling the true state at the end of each. The period is
:func:`armsync.loop.realistic.make_realistic`'s ``tick``. With ODE plants and
two-link arms the whole run is one compiled call; with MuJoCo, Python steps the engine
between a compiled ``tick`` and a compiled ``sample_both``. With ideal sensors and
actuators this is the ideal sampled loop exactly.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armsync.config.scenario import Scenario
from armsync.control.estimators import SOURCE_CODES, bandwidth_of, estimator_dtype, new_estimator
from armsync.control.params import follower_params, initial_virtual_state, leader_params
from armsync.control.rn_observer import new_rn_observer
from armsync.control.safety import new_watchdog
from armsync.engines.progress import Ticker
from armsync.errors import Interrupted
from armsync.fast.backend import resolve_backend
from armsync.fast.bound import bound_entry
from armsync.fast.family import compiled_arm, compiled_module, compiled_records, python_realistic
from armsync.hardware.actuators import actuator_dtype
from armsync.hardware.link import link_arrays, link_dtype, link_report
from armsync.hardware.sensors import (
    DIFFERENCE,
    IDEAL,
    quantize,
    sensor_buffer,
    sensor_dtype,
    sensor_settings_dtype,
)
from armsync.loop.realistic import (
    ENGINE_WARNING,
    HARDWARE_SIGNALS,
    NON_FINITE_COMMAND,
    EngineViews,
    Feed,
    Records,
    settings_dtype,
)
from armsync.loop.state import (
    failure_of,
    initial_state,
    leader_samples,
    recorded,
    recording_events,
    sample_times,
    split_sizes,
    state_sizes,
)
from armsync.models.base import Array
from armsync.records import new_records
from armsync.results.result import SIGNALS, Failure, row_width, signal_width

__all__ = ["HARDWARE_SIGNALS", "run"]

def _records(sc: Scenario, y: Array) -> Records:
    """Every record of the loop, fresh, for ``sc`` starting at ``y`` (the link's queue unset)."""
    st, ss, sf = sc.simulation, sc.sensors, sc.safety
    n, m, n_f = state_sizes(sc)
    q_m0, _, q_v0, z0, _, _ = split_sizes(y, n, m, n_f)
    fs = ss.rate_hz or st.sample_rate_hz
    source = sc.follower_control.velocity_source
    RS = np.zeros(1, settings_dtype())
    RS["timeout"], RS["damping"], RS["dls_threshold"] = (sf.leader_timeout_s, sf.stop_damping,
                                                         sf.dls_threshold)
    RS["source"], RS["jitter"], RS["dt"] = SOURCE_CODES[source], ss.jitter_s, st.dt
    RS["thr"], RS["bound"] = st.singular_threshold, st.divergence_bound
    RS["substeps"], RS["over"] = st.plant_substeps, int(round(fs / st.sample_rate_hz))
    SS = np.zeros(1, sensor_settings_dtype())
    SS["step"] = 2.0 * math.pi / ss.counts_per_rev if ss.counts_per_rev else 0.0
    SS["noise_std"], SS["drop_p"], SS["delay"] = ss.noise_std, ss.drop_probability, ss.delay_s
    SS["velocity"] = IDEAL if ss.velocity == "ideal" else DIFFERENCE
    SS["filter_hz"] = ss.velocity_filter_hz
    capacity = int(math.ceil(ss.delay_s * fs)) + 3  # samples in flight, with a margin
    enc = [new_records(sensor_dtype(k)) for k in (n, n_f)]
    drives = [new_records(actuator_dtype(k)) for k in (n, n_f)]
    for A, k in zip(drives, (n, n_f), strict=True):
        for name, field in (("torque_limit", "limit"), ("torque_rate_limit", "rate")):
            v = np.broadcast_to(np.asarray(getattr(sc.actuators, name), dtype=float), (k,))
            A[field] = np.where(v > 0, v, np.inf)
    x_m0 = np.asarray(sc.leader.fk(q_m0), dtype=float)
    omega = bandwidth_of(sc.virtual.L2)
    ES = (new_records(estimator_dtype(m)) if source == "virtual-manipulator"
          else new_rn_observer(omega, q_m0) if source == "rodriguez-nijmeijer"
          else new_estimator(source, omega, x_m0))
    LS = new_records(link_dtype(n, m))
    LS["last_leader_t"], LS["x_link"] = math.nan, x_m0
    PL, PF, W, ES, LS, Em, Ef, Am, Af = (
        compiled_records(sc, r) for r in (leader_params(sc), follower_params(sc),
                                          new_watchdog(n, n_f=n_f), ES, LS, *enc, *drives))
    return Records(PL=PL, PF=PF, RS=RS, S=initial_virtual_state(PF, q_v0, z0), W=W, ES=ES,
                   LS=LS, SS=SS, Em=Em, Ef=Ef, Bm=sensor_buffer(n, capacity),
                   Bf=sensor_buffer(n_f, capacity), Am=Am, Af=Af)


def run(sc: Scenario, signals: dict[str, Array], tick: Ticker | None = None
        ) -> tuple[int, Failure | None, dict[str, Any]]:
    """Run the realistic loop; returns the samples filled, the failure and hardware data."""
    st = sc.simulation
    grid = sample_times(sc)
    y = initial_state(sc)
    q_m, dq_m, _, _, q, dq = (b.copy() for b in split_sizes(y, *state_sizes(sc)))
    R = _records(sc, y)
    F = _feed(sc, grid, R, q_m, q)
    rng = np.random.default_rng(sc.sensors.seed)
    rows = np.full((grid.size, len(SIGNALS) + len(HARDWARE_SIGNALS), row_width(sc)), np.nan)
    cond = np.full(grid.size, np.nan)
    backend = resolve_backend(sc, st.backend)
    try:
        if backend == "numba" and sc.plant.backend == "ode":
            c_m, c, c_p = _compiled_arms(sc)
            ode_loop: Any = compiled_module(sc).realistic_ode_loop
            filled, code, arm = ode_loop(grid, rng, R, F, c_m, c, c_m, c_p, q_m, dq_m, q, dq,
                                         rows, cond)
            failure = None if code == 0 else _failure(sc, code, arm, float(grid[filled]))
        elif backend == "numba" and sc.plant.backend == "mujoco" and R.RS[0]["over"] == 1 \
                and sc.sensors.jitter_s == 0:
            filled, failure = _engine_driven(sc, grid, rng, R, F, q_m, dq_m, q, dq, rows, cond,
                                             tick or Ticker(None, st.t_end))
        else:
            filled, failure = _python_driven(sc, backend, grid, rng, R, F, q_m, dq_m, q, dq,
                                             rows, cond, tick or Ticker(None, st.t_end))
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the samples recorded are kept
        _to_signals(sc, rows, cond, F, signals)
        raise Interrupted(exc, recorded(rows)) from None
    _to_signals(sc, rows, cond, F, signals)
    hardware = _hardware(R, filled, cond)
    hardware.update(link_report(R.LS[0]))
    hardware["events"] += recording_events(sc).get("events", [])
    return filled, failure, hardware


def _feed(sc: Scenario, grid: Array, R: Records, q_m: Array, q: Array) -> Feed:
    """What the run feeds the loop; the link's settings are written into ``R.LS``."""
    step = float(R.SS[0]["step"])
    q_m0, q0 = quantize(q_m, step), quantize(q, step)  # the readings before any arrives
    sf = sc.safety
    rec, arrived = leader_samples(sc, grid)  # a recorded leader (else empty)
    fields, LB, LD = link_arrays(sc.link, sc.sensors.seed, sc.simulation.sample_rate_hz, grid,
                                 q_m0)
    for name, value in fields.items():
        R.LS[name] = value
    return Feed(q_m0=q_m0, q0=q0, nan_times=np.asarray(sf.fault_leader_nan_s, dtype=float),
                gaps=np.asarray(sf.fault_leader_gap_s, dtype=float).reshape(-1, 2), rec=rec,
                arrived=arrived, LB=LB, LD=LD)


def _to_signals(sc: Scenario, rows: Array, cond: Array, F: Feed,
                signals: dict[str, Array]) -> None:
    for i, name in enumerate((*SIGNALS, *HARDWARE_SIGNALS)):  # each its own width
        signals[name] = rows[:, i, :signal_width(name.removesuffix("_meas")
                                                 .removesuffix("_cmd"), sc)]
    signals["cond_J"] = cond[:, None]
    if not sc.link.ideal:
        signals["link_age_s"] = F.LD[:, 2:3]


def _compiled_arms(sc: Scenario) -> tuple[Any, Any, Any]:
    """The leader, the follower as the law knows it and the plant, as compiled arrays."""
    return (compiled_arm(sc.leader, sc), compiled_arm(sc.controller_follower, sc),
            compiled_arm(sc.follower, sc))


def _failure(sc: Scenario, code: int, arm: int, t: float) -> Failure:
    if code == NON_FINITE_COMMAND:
        return Failure("follower", t, "non-finite command: the follower law's torque is not "
                                      "finite; it was not sent")
    return failure_of(sc, code, arm, t)


def _plants(sc: Scenario, q_m: Array, dq_m: Array, q: Array, dq: Array) -> list[Any]:
    """The leader's and the follower's plant objects, at their initial state.

    A recorded leader has no plant: a :class:`~armsync.engines.plants.StillArm` at ``q_m``.
    """
    from armsync.engines.plants import StillArm, make_plant

    st, hw = sc.simulation, sc.plant
    return [StillArm(qq, dd, name) if name == "leader" and sc.recording is not None else
            make_plant(model, qq, dd, backend=hw.backend, timestep=hw.timestep,
                       integrator=hw.integrator, substeps=st.plant_substeps, name=name)
            for name, model, qq, dd in (("leader", sc.leader, q_m, dq_m),
                                        ("follower", sc.follower, q, dq))]


def _python_driven(sc: Scenario, backend: str, grid: Array, rng: Any, R: Records, F: Feed,
                   q_m: Array, dq_m: Array, q: Array, dq: Array, rows: Array, cond: Array,
                   tick: Ticker) -> tuple[int, Failure | None]:
    """The loop with plant objects (MuJoCo, or any ODE plant) stepped from Python."""
    from armsync.engines.plants import PlantInstability

    n, _, n_f = state_sizes(sc)
    plants = _plants(sc, q_m, dq_m, q, dq)
    if backend == "numba":
        c_m, c, _ = _compiled_arms(sc)
        fast = compiled_module(sc)
        period: Any = fast.realistic_tick
        sample: Any = fast.realistic_sample
    else:
        c_m, c = sc.leader, sc.controller_follower
        real = python_realistic(backend)
        period, sample = real.tick, real.sample_both
    D = np.zeros((10, n_f))
    held = [np.zeros(n), np.zeros(n_f)]
    over = int(R.RS[0]["over"])
    pm, pf = plants
    rec = F.rec
    if rec.shape[1]:  # a recorded leader has no plant
        plants = [pf]
    sample(rng, R, float(grid[0]), pm.q, pm.dq, pf.q, pf.dq)
    for k in range(grid.size):
        t = float(grid[k])
        tick(t)
        q_m, dq_m = (pm.q, pm.dq) if not rec.shape[1] else (rec[1, k], rec[2, k])
        code, arm, lag, tau_m, tau = period(k, grid, rng, R, F, c_m, c, q_m, dq_m, pf.q, pf.dq,
                                            D, rows[k], cond[k:k + 1])
        if code != 0:
            return k, _failure(sc, code, arm, t)
        if k == grid.size - 1:
            break
        h_s = (float(grid[k + 1]) - t) / over
        try:
            for j in range(over):
                for plant in plants:
                    i = 0 if plant is pm else 1
                    if j == 0 and lag > 0:
                        plant.step(held[i], lag)
                    plant.step((tau_m, tau)[i], h_s - (lag if j == 0 else 0.0))
                    held[i] = (tau_m, tau)[i]
                t_s = float(grid[k + 1]) if j == over - 1 else t + (j + 1) * h_s
                sample(rng, R, t_s, pm.q, pm.dq, pf.q, pf.dq)
        except PlantInstability as exc:
            return k + 1, Failure("leader" if exc.arm == "leader" else "follower",
                                  float(grid[k + 1]), str(exc))
    return grid.size, None


def _engine_driven(sc: Scenario, grid: Array, rng: Any, R: Records, F: Feed, q_m: Array,
                   dq_m: Array, q: Array, dq: Array, rows: Array, cond: Array, tick: Ticker
                   ) -> tuple[int, Failure | None]:
    """MuJoCo plants: per period two ``mj_step`` calls and one compiled call, nothing else.

    The compiled period reads the engine's state and warning counters and writes its
    controls through MuJoCo's own arrays (views), so no array crosses Python.
    """
    import mujoco

    from armsync.engines.plants import MujocoPlant

    hw, n = sc.plant, sc.leader.n
    plants = _plants(sc, q_m, dq_m, q, dq)
    pm, pf = plants
    assert isinstance(pf, MujocoPlant)
    df = pf.data
    if isinstance(pm, MujocoPlant):
        dm = pm.data
        lead = (dm.qpos, dm.qvel, dm.warning.number, pm.warning_baseline, dm.ctrl)
    else:  # a recorded leader: no engine; its encoders sample the still initial state
        none = np.zeros_like(pf.warning_baseline)
        lead = (pm.q, pm.dq, none, none.copy(), np.zeros(n))
    V = EngineViews(qpos_m=lead[0], qvel_m=lead[1], qpos=df.qpos, qvel=df.qvel, warn_m=lead[2],
                    warn0_m=lead[3], warn=df.warning.number, warn0=pf.warning_baseline,
                    ctrl_m=lead[4], ctrl=df.ctrl)
    nsteps = np.maximum(1, np.rint(np.diff(grid) / hw.timestep)).astype(int).tolist()
    c_m, c, _ = _compiled_arms(sc)
    D = np.zeros((10, sc.follower.n))
    args = (grid, rng, R, F, c_m, c, V, D, rows, cond)
    period = bound_entry(compiled_module(sc).realistic_engine_period, 0, *args)
    step, mf = mujoco.mj_step, pf.model
    mm = pm.model if isinstance(pm, MujocoPlant) else None
    for k in range(grid.size):
        t = float(grid[k])
        tick(t)
        code, arm = period(k, *args)
        if code == ENGINE_WARNING:
            plant = (pm, pf)[0 if arm == 0 else 1]
            return k, Failure(plant.name, t,  # type: ignore[arg-type]
                              plant.warning_message(plant.new_warnings()))
        if code != 0:
            return k, _failure(sc, code, arm, t)
        if k == grid.size - 1:
            break
        if mm is not None:
            step(mm, dm, nstep=nsteps[k])
        step(mf, df, nstep=nsteps[k])
    return grid.size, None


def _hardware(R: Records, filled: int, cond: Array) -> dict[str, Any]:
    """What the hardware did: saturation, drops, missed samples, safe mode, DLS, cond(J)."""
    W = R.W[0]
    sf = R.RS[0]
    events = [] if math.isnan(W["safe_since"]) else [
        {"t_s": float(W["safe_since"]), "event": "safe-mode",
         "reason": f"no valid leader sample for more than {float(sf['timeout']):g} s"}]
    return {
        "saturated_fraction": {arm: int(A[0]["saturated"]) / max(int(A[0]["updates"]), 1)
                               for arm, A in (("leader", R.Am), ("follower", R.Af))},
        "dropped_fraction": {arm: int(E[0]["dropped"]) / max(int(E[0]["samples"]), 1)
                             for arm, E in (("leader", R.Em), ("follower", R.Ef))},
        "leader_samples_missed": int(W["missed"]),
        "events": events,
        "dls_active_fraction": int(R.LS[0]["dls_steps"]) / max(filled, 1),
        "max_condition_number": float(np.nanmax(cond[:max(filled, 1)])),
    }
