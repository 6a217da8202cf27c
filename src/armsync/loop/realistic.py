r"""The realistic loop composed once: sensors, link, laws, drives, plants, on records.

:func:`make_realistic` composes the pure functions of :mod:`armsync.control` (encoders,
safety layer, estimators, drives, the laws) and the arm family's term functions into:

``tick``
    One controller period up to the torques the plants receive, with its row of
    signals: read the encoders (delay, drops), draw the update jitter, the leader's
    tracker on its measured state, the link to the follower side (``[link]``, fault
    injection), the
    follower's command (virtual manipulator behind the safety layer, or another
    leader-velocity source), the drives.
``sample_both``
    Both arms' encoders sample the true state.
``ode_loop``
    The whole run with the model's ODE as the plant (RK4, torques held), compiled end
    to end for two-link arms. A physics-engine plant is stepped from Python between a
    ``tick`` and a ``sample_both`` instead (:mod:`armsync.engines.realistic`).

Per controller sample ``t_k`` the order of operations, and of the random draws (encoder
noise and drops, jitter), is that of the original description in
``docs/realistic.md``; the same seed gives the same run, compiled or not.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numba.extending import register_jitable

from armsync.control.rn_observer import RODRIGUEZ_NIJMEIJER, make_rn_reference
from armsync.control.safety import all_finite
from armsync.control.sync import NON_FINITE, make_source_step
from armsync.hardware.actuators import actuate
from armsync.hardware.link import link_step
from armsync.hardware.sensors import sensor_read, sensor_sample
from armsync.linalg import mv, put, singular_values
from armsync.loop.compose import Loop
from armsync.loop.state import check_block, write_signals
from armsync.models.base import Array
from armsync.results.result import SIGNALS

#: Failure code of a tick whose follower torque is not finite (codes 1-3: check_block).
NON_FINITE_COMMAND = 4
#: Failure code of a physics-engine period whose engine raised a warning.
ENGINE_WARNING = 5
#: Rows of a realistic run beyond :data:`armsync.results.result.SIGNALS`, in order.
HARDWARE_SIGNALS = ("q_m_meas", "dq_m_meas", "q_meas", "dq_meas", "tau_m_cmd", "tau_cmd")
VIRTUAL_MANIPULATOR = 0


def settings_dtype() -> np.dtype:
    """Fields of the loop's constant settings."""
    return np.dtype([("timeout", "f8"), ("damping", "f8"), ("dls_threshold", "f8"),
                     ("source", "i8"), ("jitter", "f8"), ("dt", "f8"), ("thr", "f8"),
                     ("bound", "f8"), ("substeps", "i8"), ("over", "i8")])


class Records(NamedTuple):
    """The loop's settings and state, each a one-element structured array (a record).

    ``PL``, ``PF``: the leader's and the follower's law parameters; ``RS``: the loop's
    settings (:func:`settings_dtype`); ``S``: the virtual manipulator; ``W``: the
    watchdog; ``ES``: the estimator of another velocity source; ``LS``: the link;
    ``SS``: the sensor settings; ``Em``, ``Ef``: the encoders, with their ring buffers
    ``Bm``, ``Bf`` (plain arrays: their length follows the delay, which must not change a
    compiled type); ``Am``, ``Af``: the drives. The engines pass the arrays; each function
    takes the records it reads by ``[0]`` (a view: writes land in the array).
    """

    PL: Any
    PF: Any
    RS: Any
    S: Any
    W: Any
    ES: Any
    LS: Any
    SS: Any
    Em: Any
    Ef: Any
    Bm: Array
    Bf: Array
    Am: Any
    Af: Any


class Feed(NamedTuple):
    """What a run feeds the loop besides the plants' state.

    ``q_m0``, ``q0``: the readings before the first sample arrives (quantized initial
    positions); ``nan_times``, ``gaps``: the injected faults; ``rec``, ``arrived``: a
    recorded leader (:func:`armsync.recording.hold.leader_arrays`; ``(3, 0, n)`` and
    ``(0,)`` for a simulated one); ``LB``, ``LD``: the network link's packet queue and
    draws (:func:`armsync.hardware.link.link_arrays`).
    """

    q_m0: Array
    q0: Array
    nan_times: Array
    gaps: Array
    rec: Array
    arrived: Array
    LB: Array
    LD: Array


class EngineViews(NamedTuple):
    """A physics engine's own arrays the compiled period reads and writes (views).

    Positions, velocities, warning counters (now and at the start) and controls of the
    leader's engine (``_m``) and the follower's.
    """

    qpos_m: Array
    qvel_m: Array
    qpos: Array
    qvel: Array
    warn_m: Array
    warn0_m: Array
    warn: Array
    warn0: Array
    ctrl_m: Array
    ctrl: Array


#: The first row of :data:`HARDWARE_SIGNALS` in a realistic run's rows.
FIRST_HARDWARE_ROW = len(SIGNALS)


@register_jitable
def write_hardware(row: Array, q_m_meas: Array, dq_m_meas: Array, q_meas: Array,
                   dq_meas: Array, tau_m_cmd: Array, tau_cmd: Array) -> None:
    """The rows of :data:`HARDWARE_SIGNALS` of one sample, in order, after the signals."""
    put(row[FIRST_HARDWARE_ROW], q_m_meas)
    put(row[FIRST_HARDWARE_ROW + 1], dq_m_meas)
    put(row[FIRST_HARDWARE_ROW + 2], q_meas)
    put(row[FIRST_HARDWARE_ROW + 3], dq_meas)
    put(row[FIRST_HARDWARE_ROW + 4], tau_m_cmd)
    put(row[FIRST_HARDWARE_ROW + 5], tau_cmd)


class Realistic(NamedTuple):
    """The pieces of the realistic loop for one arm family (see :func:`make_realistic`)."""

    tick: Callable[..., Any]
    sample_both: Callable[..., Any]
    ode_loop: Callable[..., Any]
    engine_period: Callable[..., Any]


def make_realistic(loop: Loop, kinematics: Callable[..., Any], dynamics: Callable[..., Any],
                   singularity: Callable[..., Any]) -> Realistic:
    """The realistic loop on top of ``loop`` (:func:`~armsync.loop.compose.make_loop`)."""
    leader_command, command, plant_rk4 = loop.leader_command, loop.command, loop.plant_rk4
    desired = loop.desired
    rn_reference = make_rn_reference(dynamics)
    follow_reference, source_step = make_source_step(dynamics)  # as the controller's

    @register_jitable
    def tick(k: int, times: Array, rng: Any, R: Records, F: Feed, c_m: Any, c: Any,
             q_m: Array, dq_m: Array, q: Array, dq: Array, D: Array, row: Array, cond: Array
             ) -> tuple[int, int, float, Array, Array]:
        """One controller period; returns ``(code, arm, lag, tau_m, tau)`` (code 0: ok).

        ``q_m``, ``dq_m``, ``q``, ``dq``: the plants' true state; ``D``: the follower
        command's diagnostics (:data:`armsync.control.sync.DIAGNOSTICS`); ``row``,
        ``cond``: this sample's row of signals and condition number, written.
        A recorded leader (``F.rec``): the link carries ``rec[0, k]``, new when
        ``arrived[k]``; ``q_m``, ``dq_m`` are ``rec[1, k]``, ``rec[2, k]``; no leader
        tracker runs (``tau_m`` NaN) and the leader's encoders are not read. With
        ``LS["on"]`` the follower side gets the leader's sample through
        :func:`~armsync.hardware.link.link_step`.
        """
        PL, PF, RS, S, W, ES, LS = R.PL[0], R.PF[0], R.RS[0], R.S[0], R.W[0], R.ES[0], R.LS[0]
        SS, Em, Ef, Bm, Bf, Am, Af = R.SS[0], R.Em[0], R.Ef[0], R.Bm, R.Bf, R.Am[0], R.Af[0]
        q_m0, q0, nan_times, gaps = F.q_m0, F.q0, F.nan_times, F.gaps
        rec, arrived, LB, LD = F.rec, F.arrived, F.LB, F.LD
        n, n_f = len(q_m0), len(q0)  # the leader's and the follower's joints (n != m: any)
        recorded = rec.shape[1] > 0
        t = times[k]
        code = check_block(q_m, dq_m, singularity(c_m, q_m), RS["thr"], RS["bound"])
        if code != 0:
            return code, 0, 0.0, np.zeros(n), np.zeros(n_f)
        code = check_block(q, dq, singularity(c, q), RS["thr"], RS["bound"])
        if code != 0:
            return code, 2, 0.0, np.zeros(n), np.zeros(n_f)
        zero, zero_f = np.zeros(n), np.zeros(n_f)
        has_m = False if recorded else sensor_read(Em, Bm, SS, t)
        has_f = sensor_read(Ef, Bf, SS, t)
        qm_meas = Em["latest_q"].copy() if has_m else q_m0.copy()  # before the first: at rest
        dqm_meas = Em["latest_dq"].copy() if has_m else zero.copy()
        if recorded:  # the receiver's latest sample of the recording (NaN: missing)
            qm_meas = rec[0, k].copy()
            put(dqm_meas, dq_m)
        qf_meas = Ef["latest_q"].copy() if has_f else q0.copy()
        dqf_meas = Ef["latest_dq"].copy() if has_f else zero_f.copy()
        t_u = t + rng.uniform(0.0, RS["jitter"]) if RS["jitter"] > 0.0 else t
        tau_m_cmd = np.full(n, np.nan)  # a recorded leader: no tracker, no torque
        if recorded:
            x_d, dx_d, _ = desired(PL, t_u, -1)
        else:
            tau_m_law, x_d, dx_d, _, _ = leader_command(PL, t_u, -1, c_m, qm_meas, dqm_meas)
            put(tau_m_cmd, tau_m_law)
        x_m, J_m = kinematics(c_m, q_m)
        dx_m = mv(J_m, dq_m)  # true: only the oracle-ff law and the oracle source read it
        t_lead = Em["latest_t"] if has_m else math.nan
        present = (not has_m) or t_lead != LS["last_leader_t"]  # a new leader sample
        if recorded:
            present = arrived[k]
        LS["last_leader_t"] = t_lead
        link = qm_meas.copy()
        if LS["on"]:  # the network link: the newest packet received, by stamp
            if recorded and arrived[k]:
                LS["src_t"] = t
            stamp = LS["src_t"] if recorded else t_lead
            link, present, age = link_step(LS, LB, t, stamp, qm_meas, k % LS["every"] == 0,
                                           LD[k, 0], LD[k, 1])
            LD[k, 2] = age
        for i in range(len(gaps)):  # injected: nothing arrives
            if gaps[i, 0] <= t < gaps[i, 1]:
                present = False
        if present:
            for i in range(len(nan_times)):  # injected: a NaN sample
                if abs(t - nan_times[i]) < 0.5 * RS["dt"]:
                    link[:] = np.nan
        if RS["source"] != VIRTUAL_MANIPULATOR:
            valid = present and all_finite(link)
            if valid:
                put(LS["x_link"], kinematics(c_m, link)[0])
            # the diagnostics rows: x_v, dx_v hold the reference, e_v = x_ref - x_m (the
            # true leader), z zeros (make_source_step); no watchdog here
            if RS["source"] == RODRIGUEZ_NIJMEIJER:
                x_ref, v_ref, a_ref, _ = rn_reference(ES, t_u, c_m, link, valid, tau_m_cmd)
                follow_reference(PF, c, qf_meas, dqf_meas, x_ref, v_ref, a_ref, x_m, D)
            else:  # SyncController's source command runs this very step
                source_step(PF, ES, t_u, c, LS["x_link"].copy(), x_m, qf_meas, dqf_meas, dx_m,
                            D)
            tau_cmd = D[0].copy()
        else:
            code, _ = command(PF, S, W, t_u, c_m, c, link, present, qf_meas, dqf_meas, dx_m,
                              RS["timeout"], RS["damping"], D)
            if code == NON_FINITE:
                return NON_FINITE_COMMAND, 2, 0.0, zero, zero_f
            tau_cmd = D[0].copy()
        sv = singular_values(kinematics(c, qf_meas)[1])
        cond[0] = sv[0] / sv[-1] if sv[-1] > 0 else np.inf
        if sv[-1] < RS["dls_threshold"]:
            LS["dls_steps"] += 1
        if RS["source"] == VIRTUAL_MANIPULATOR:
            code = check_block(S["q_v"], S["z"], singularity(c_m, S["q_v"]), RS["thr"],
                               RS["bound"])
            if code != 0:
                return code, 1, 0.0, zero, zero_f
        h = times[k + 1] - t if k < len(times) - 1 else RS["dt"]
        tau_m = tau_m_cmd.copy() if recorded else actuate(Am, tau_m_cmd, h)
        tau = actuate(Af, tau_cmd, h)
        x, J = kinematics(c, q)
        q_v = S["q_v"].copy() if RS["source"] == VIRTUAL_MANIPULATOR else np.full(n, np.nan)
        write_signals(row, x_d, dx_d, x_m, dx_m, D[2], D[3], x, mv(J, dq), D[4], D[5], D[8],
                      D[9], q_m, dq_m, q_v, q, dq, tau_m, tau)
        write_hardware(row, qm_meas, dqm_meas, qf_meas, dqf_meas, tau_m_cmd, tau_cmd)
        return 0, 0, t_u - t, tau_m, tau

    @register_jitable
    def sample_both(rng: Any, R: Records, t: float, q_m: Array, dq_m: Array, q: Array,
                    dq: Array) -> None:
        """The leader's encoders, then the follower's, sample the true state at ``t``."""
        SS = R.SS[0]
        sensor_sample(R.Em[0], R.Bm, SS, rng, t, q_m, dq_m)
        sensor_sample(R.Ef[0], R.Bf, SS, rng, t, q, dq)

    @register_jitable
    def ode_loop(times: Array, rng: Any, R: Records, F: Feed, c_m: Any, c: Any, c_pm: Any,
                 c_p: Any, q_m: Array, dq_m: Array, q: Array, dq: Array, rows: Array,
                 cond: Array) -> tuple[int, int, int]:
        """The whole run with ODE plants; returns ``(samples filled, code, arm)``.

        With a recorded leader (``F.rec``, as in ``tick``) only the follower's plant is
        integrated.
        """
        rec = F.rec
        recorded = rec.shape[1] > 0
        n, n_f = len(F.q_m0), len(F.q0)
        D = np.zeros((10, n_f))
        held_m: Array = np.zeros(n)
        held: Array = np.zeros(n_f)
        RS = R.RS[0]
        N, substeps, over = len(times), RS["substeps"], RS["over"]
        sample_both(rng, R, times[0], q_m, dq_m, q, dq)
        for k in range(N):
            if recorded:
                code, arm, lag, tau_m, tau = tick(k, times, rng, R, F, c_m, c, rec[1, k],
                                                  rec[2, k], q, dq, D, rows[k], cond[k:k + 1])
            else:
                code, arm, lag, tau_m, tau = tick(k, times, rng, R, F, c_m, c, q_m, dq_m, q,
                                                  dq, D, rows[k], cond[k:k + 1])
            if code != 0:
                return k, code, arm
            if k == N - 1:
                break
            t = times[k]
            h_s = (times[k + 1] - t) / over  # sensor period; the jitter falls in its first
            for j in range(over):
                if j == 0 and lag > 0.0:  # the previous torques act until the late update
                    if not recorded:
                        q_m, dq_m = plant_rk4(c_pm, q_m, dq_m, held_m, lag, substeps)
                    q, dq = plant_rk4(c_p, q, dq, held, lag, substeps)
                step = h_s - (lag if j == 0 else 0.0)
                if not recorded:
                    q_m, dq_m = plant_rk4(c_pm, q_m, dq_m, tau_m, step, substeps)
                q, dq = plant_rk4(c_p, q, dq, tau, step, substeps)
                held_m, held = tau_m, tau
                t_s = times[k + 1] if j == over - 1 else t + (j + 1) * h_s
                sample_both(rng, R, t_s, q_m, dq_m, q, dq)
        return N, 0, 0

    @register_jitable
    def engine_period(k: int, times: Array, rng: Any, R: Records, F: Feed, c_m: Any, c: Any,
                      V: EngineViews, D: Array, rows: Array, cond: Array) -> tuple[int, int]:
        """A physics-engine period: the encoders sample the engine at ``t_k``, then ``tick``.

        The torques go straight into the engine's controls; the row ``k`` of ``rows`` and
        ``cond`` is written. ``V`` holds the engine's own arrays; the caller steps the
        engine to ``t_{k+1}`` in between. A recorded leader (``F.rec``) has no engine:
        ``V.qpos_m``, ``V.qvel_m`` stay its initial state, which its encoders sample, and
        ``tick`` gets ``rec[1, k]``, ``rec[2, k]``. Returns ``(code, arm)``: a ``tick``
        code, or :data:`ENGINE_WARNING` when a warning counter rose (the engine would
        reset its state silently).
        """
        for i in range(len(V.warn_m)):
            if V.warn_m[i] > V.warn0_m[i]:
                return ENGINE_WARNING, 0
            if V.warn[i] > V.warn0[i]:
                return ENGINE_WARNING, 2
        q_m, dq_m, q, dq = V.qpos_m.copy(), V.qvel_m.copy(), V.qpos.copy(), V.qvel.copy()
        sample_both(rng, R, times[k], q_m, dq_m, q, dq)
        if F.rec.shape[1] > 0:  # a recorded leader (as ode_loop passes it to tick)
            q_m, dq_m = F.rec[1, k].copy(), F.rec[2, k].copy()
        code, arm, _, tau_m, tau = tick(k, times, rng, R, F, c_m, c, q_m, dq_m, q, dq, D,
                                        rows[k], cond[k:k + 1])
        if code == 0:
            V.ctrl_m[:] = tau_m
            V.ctrl[:] = tau
        return code, arm

    return Realistic(tick, sample_both, ode_loop, engine_period)
