"""The realistic engine: sensors, a link, actuators and a plant backend around the laws.

Per controller sample ``t_k``: each controller reads the newest sensor sample that has
arrived (delay, drops); the leader tracker and
:class:`~armsync.controller.SyncController` compute commands at the (jittered) update
time; the actuators saturate and rate-limit them; the plants (the model's ODE or
MuJoCo) are advanced to ``t_{k+1}`` in sensor periods. With an ODE plant and ideal
sensors and actuators this is the ideal sampled loop exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armsync.config import Scenario
from armsync.control.leader import leader_torque
from armsync.engines.state import initial_state, sample_times
from armsync.models.base import ArmModel, Array
from armsync.progress import Ticker
from armsync.result import ArmName, Failure


def check_arm(sc: Scenario, arm: ArmName, model: ArmModel, t: float, block: Array
              ) -> Failure | None:
    """Failure of one arm's block ``(q, dq)`` (``(q_v, z)`` for the virtual one), if any."""
    from armsync.engines.state import FAIL_REASONS, check_block

    n = sc.leader.n
    st = sc.simulation
    code = check_block(block[:n], block[n:], model.singularity_measure(block[:n])
                       if np.all(np.isfinite(block[:n])) else np.inf, st.singular_threshold,
                       st.divergence_bound)
    if code == 0:
        return None
    if code == 2:
        return Failure(arm, t, f"{FAIL_REASONS[2]} {st.divergence_bound:g}")
    if code == 3:
        return Failure(arm, t, f"singular configuration: singularity measure "
                               f"{model.singularity_measure(block[:n]):.3g} < "
                               f"{st.singular_threshold:g}")
    return Failure(arm, t, FAIL_REASONS[code])


#: Extra signals of runs with hardware effects (measured values and commands).
HARDWARE_SIGNALS = ("q_m_meas", "dq_m_meas", "q_meas", "dq_meas", "tau_m_cmd", "tau_cmd")


def run(sc: Scenario, signals: dict[str, Array], tick: Ticker | None = None
        ) -> tuple[int, Failure | None, dict[str, Any]]:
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
    tick = tick or Ticker(None, st.t_end)
    for k, t in enumerate(grid):
        t = float(t)
        tick(t)
        pm, pf = plants["leader"], plants["follower"]
        failure = (check_arm(sc, "leader", sc.leader, t, np.concatenate([pm.q, pm.dq]))
                   or check_arm(sc, "follower", sc.follower, t, np.concatenate([pf.q, pf.dq])))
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
        failure = None if est is not None else check_arm(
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
    hardware: dict[str, Any] = {
        "saturated_fraction": {arm: a.saturated / max(a.updates, 1) for arm, a in acts.items()},
        "dropped_fraction": {arm: s.dropped / max(s.samples, 1) for arm, s in sensors.items()},
        "leader_samples_missed": ctrl.leader_samples_missed,
        "events": list(ctrl.events),
        "dls_active_fraction": dls_steps / max(filled, 1),
        "max_condition_number": float(np.nanmax(signals["cond_J"][:max(filled, 1)])),
    }
    return filled, failure, hardware


