r"""The closed loop composed once from the laws: leader tracker, follower side, plants.

:func:`make_loop` takes an arm family's term functions and returns the loop's pieces
as functions on arrays: the continuous right-hand side, the signals at one sample and
the sampled-data loop. The numpy engines call them as they are, with the arms' model
objects as parameters; :mod:`armsync.fast` compiles the same functions with numba for
closed-form arms. No engine re-implements a law or re-lists the state.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numba.extending import register_jitable

from armsync.control.leader import leader_law
from armsync.control.sync import make_follower_side
from armsync.linalg import fresh, mv, put, sub
from armsync.loop.state import (
    CROSSED,
    check_block,
    crossed,
    jacobian_det,
    split_state,
    write_signals,
)
from armsync.models.base import (
    Array,
    arm_dynamics,
    arm_joint_dynamics,
    arm_kinematics,
    arm_regressor,
    arm_singularity,
)
from armsync.models.integrate import make_rk4
from armsync.models.opspace import forward_dynamics, joint_torque, opspace_from_joint
from armsync.models.path import line_point, trapezoid_arc


@register_jitable
def continuous_state(y: Array, PL: Any) -> tuple[Array, Array, Array, Array, Array, Array]:
    """The blocks of the continuous loop's ``y``: a simulated leader has ``m`` joints.

    ``m`` is the path's dimension (``PL["x_start"]``); the follower's ``n`` is what is
    left, ``(len(y) - 4 m) / 2``.
    """
    m = len(PL["x_start"])
    return split_state(y, m, m, (y.size - 4 * m) // 2)


class Loop(NamedTuple):
    """The pieces of the closed loop for one arm family (see :func:`make_loop`)."""

    leader_command: Callable[..., Any]
    follower_side: Callable[..., Any]
    controller_step: Callable[..., Any]
    command: Callable[..., Any]
    plant_accel: Callable[..., Any]
    plant_rk4: Callable[..., Any]
    rhs: Callable[..., Any]
    signals_at: Callable[..., Any]
    sampled_loop: Callable[..., Any]
    desired: Callable[..., Any]
    recorded_loop: Callable[..., Any]


def make_loop(kinematics: Callable[..., Any], dynamics: Callable[..., Any],
              joint_dynamics: Callable[..., Any], singularity: Callable[..., Any],
              controller_step: Callable[..., Any] | None = None,
              regressor: Callable[..., Any] | None = arm_regressor,
              plant_accel: Callable[..., Any] | None = None, arrays: bool = False,
              signed_singularity: Callable[..., Any] | None = None) -> Loop:
    """The closed loop for arms whose terms come from these functions.

    ``kinematics(c, q) -> (x, J)``, ``dynamics(c, q, dq) -> (x, J, dJ, M, C, F, g)``,
    ``joint_dynamics(c, q, dq) -> (M, C, F, g)`` (the plants'),
    ``singularity(c, q) -> float``; ``c`` is an arm's parameter (a coefficient array
    when compiled, a model object in the numpy path). ``A = (c_m, c, c_pm, c_p)``
    holds the leader's and follower's model as the laws know them and as the plants
    have them (equal in every built-in scenario). ``controller_step`` replaces the
    composed controller sample by another implementation of the same form (the fused
    6-DOF step of :mod:`armsync.fast.pose`; Python loops only). ``regressor(c, q, dq,
    v, a) -> (Y, known)`` is the follower's, for the adaptive law (``None``: none).
    ``plant_accel(c, q, dq, tau) -> ddq`` is Eq. (1) solved by the arm family's own
    algorithm (URDF arms: the articulated-body algorithm, :mod:`armsync.models.chain_aba`,
    no mass matrix formed), in place of :func:`~armsync.models.opspace.forward_dynamics` on
    ``joint_dynamics``. ``arrays``: the follower
    side returns arrays whatever the shapes (:func:`armsync.control.sync.make_side`).
    ``signed_singularity(c, q) -> (measure, det J)`` gives both of the sample checks
    from one evaluation of the arm's Jacobian (default: ``singularity`` and
    :func:`~armsync.loop.state.jacobian_det` of ``kinematics``).
    """

    @register_jitable
    def desired(PL: Any, t: float, phase: int) -> tuple[Array, Array, Array]:
        """``(x_d, dx_d, ddx_d)`` of the path at ``t`` (``phase < 0``: from ``t``)."""
        s, ds, dds = trapezoid_arc(t, phase, PL["t_c"], PL["t_f"], PL["length"], PL["v"],
                                   PL["a"])
        return line_point(PL["x_start"], PL["unit"], s, ds, dds)

    @register_jitable
    def leader_command(PL: Any, t: float, phase: int, c_m: Any, q_m: Array, dq_m: Array
                       ) -> tuple[Array, Array, Array, Array, Array]:
        """``(tau_m, x_d, dx_d, x_m, dx_m)`` of the leader's tracker at ``t``."""
        x_d, dx_d, ddx_d = desired(PL, t, phase)
        x, J, dJ, M, C, F, g = dynamics(c_m, q_m, dq_m)
        M_x, C_x, F_x, g_x, _ = opspace_from_joint(M, C, F, g, J, dJ, 0.0)
        dx = mv(J, dq_m)
        tau_x = leader_law(x, dx, M_x, C_x, F_x, g_x, x_d, dx_d, ddx_d, PL["K_p"], PL["K_d"])
        return joint_torque(J, tau_x), x_d, dx_d, x, dx

    follower_side, composed_step, command = make_follower_side(kinematics, dynamics,
                                                                controller_step, regressor,
                                                                arrays)
    controller_step = composed_step if controller_step is None else controller_step

    @register_jitable
    def matrix_accel(c: Any, q: Array, dq: Array, tau: Array) -> Array:
        """The plant, Eq. (1): joint accelerations under the torque ``tau``."""
        M, C, F, g, f = joint_dynamics(c, q, dq)
        return forward_dynamics(M, C, F, g, dq, sub(tau, f))  # (1), friction f opposing

    plant_accel = matrix_accel if plant_accel is None else plant_accel

    plant_rk4 = make_rk4(plant_accel)

    @register_jitable
    def rhs(t: float, y: Array, phase: int, PL: Any, PF: Any, c_m: Any, c: Any, c_pm: Any,
            c_p: Any) -> Array:
        """The continuous closed loop ``dy/dt``, ``y = (q_m, dq_m, q_v, z, q, dq)``.

        A simulated leader has as many joints as coordinates (``m``, the path's); the
        follower has ``n >= m`` (:func:`~armsync.loop.state.split_state`).
        """
        q_m, dq_m, q_v, z, q, dq = continuous_state(y, PL)
        tau_m, _, _, _, dx_m = leader_command(PL, t, phase, c_m, q_m, dq_m)
        out = follower_side(PF, c_m, c, q_m, q_v, z, q, dq, dx_m, PF["theta0"])
        dy = np.empty(y.size)
        b = continuous_state(dy, PL)
        put(b[0], dq_m)
        put(b[1], plant_accel(c_pm, q_m, dq_m, tau_m))  # (1)
        put(b[2], out[1])  # dq_v
        put(b[3], out[2])  # dz
        put(b[4], dq)
        put(b[5], plant_accel(c_p, q, dq, out[0]))  # (1)
        return dy

    @register_jitable
    def signals_at(t: float, y: Array, PL: Any, PF: Any, c_m: Any, c: Any, row: Array
                   ) -> None:
        """The recorded signals of the continuous loop at one sample, into ``row``."""
        q_m, dq_m, q_v, z, q, dq = continuous_state(y, PL)
        tau_m, x_d, dx_d, _, dx_m = leader_command(PL, t, -1, c_m, q_m, dq_m)
        tau, _, _, x_m, x_v, dx_v, e_v, x, dx, e, s, _ = follower_side(
            PF, c_m, c, q_m, q_v, z, q, dq, dx_m, PF["theta0"])
        write_signals(row, x_d, dx_d, x_m, dx_m, x_v, dx_v, x, dx, e_v, z, e, s, q_m, dq_m,
                      q_v, q, dq, tau_m, tau)

    @register_jitable
    def measure_and_det(c: Any, q: Array) -> tuple[float, float]:
        return singularity(c, q), jacobian_det(kinematics(c, q)[1])

    signed = measure_and_det if signed_singularity is None else signed_singularity

    @register_jitable
    def check_arm(c: Any, q: Array, dq: Array, thr: float, bound: float, sign: Array,
                  i: int) -> int:
        """The failure code of one arm's sample (:func:`check_block`, :data:`CROSSED`).

        ``sign[i]`` holds the arm's ``det J`` at its previous sample (0: none): a sign
        change means it passed through a singularity between the two samples.
        """
        measure, det = signed(c, q)
        code = check_block(q, dq, measure, thr, bound)
        if code != 0:
            return code
        if crossed(sign[i], det):
            return CROSSED
        sign[i] = det
        return 0

    @register_jitable
    def check_arms(c_m: Any, c_p: Any, q_m: Array, dq_m: Array, q: Array, dq: Array,
                   thr: float, bound: float, sign: Array) -> tuple[int, int]:
        """The failure code of the leader's or the follower's state and its arm (0, 2)."""
        code = check_arm(c_m, q_m, dq_m, thr, bound, sign, 0)
        if code != 0:
            return code, 0
        return check_arm(c_p, q, dq, thr, bound, sign, 2), 2

    @register_jitable
    def step_and_record(PF: Any, S: Any, t: float, c_m: Any, c: Any, q_m_seen: Array,
                        q_m: Array, dq_m: Array, q: Array, dq: Array, x_d: Array,
                        dx_d: Array, dx_m: Array, tau_m: Array, D: Array, row: Array,
                        theta_row: Array, thr: float, bound: float, sign: Array) -> int:
        """One controller sample on ``q_m_seen``, checked, recorded into ``row``.

        The virtual manipulator's state is checked after the step (``sign[1]``: its
        ``det J`` at the previous sample, :func:`check_arm`); the sample's signals go
        into ``row`` and the adaptive estimate into ``theta_row``. Returns the failure code
        of the virtual manipulator's state (0: none).
        """
        controller_step(PF, S, t, c_m, c, q_m_seen, q, dq, dx_m, D)
        code = check_arm(c_m, S["q_v"], S["z"], thr, bound, sign, 1)
        if code != 0:
            return code
        write_signals(row, x_d, dx_d, D[1], dx_m, D[2], D[3], D[6], D[7], D[4], D[5],
                      D[8], D[9], q_m, dq_m, S["q_v"], q, dq, tau_m, D[0])
        put(theta_row, S["theta"])
        return 0

    @register_jitable
    def sampled_loop(PL: Any, PF: Any, S: Any, c_m: Any, c: Any, c_pm: Any, c_p: Any,
                     q_m: Array, dq_m: Array, q: Array, dq: Array, times: Array,
                     substeps: int, thr: float, bound: float, out: Array, theta_out: Array
                     ) -> tuple[int, int, int]:
        """The sampled-data loop with ideal sensors; torques held between samples (ZOH).

        ``out[k]`` receives the signals of sample ``k``, ``theta_out[k]`` the adaptive
        law's estimate (``theta_0`` throughout for the other laws). Returns ``(samples filled,
        failure code, arm)`` with the codes of :func:`check_block` and arms 0 leader,
        1 virtual, 2 follower.
        """
        n = len(q)
        D = np.empty((10, n))
        sign = np.zeros(3)  # det J of leader, virtual, follower at the previous sample
        for k in range(times.size):
            t = times[k]
            code, arm = check_arms(c_pm, c_p, q_m, dq_m, q, dq, thr, bound, sign)
            if code != 0:
                return k, code, arm
            tau_m, x_d, dx_d, _, dx_m = leader_command(PL, t, -1, c_m, q_m, dq_m)
            code = step_and_record(PF, S, t, c_m, c, q_m, q_m, dq_m, q, dq, x_d, dx_d, dx_m,
                                   tau_m, D, out[k], theta_out[k], thr, bound, sign)
            if code != 0:
                return k, code, 1
            if k == times.size - 1:
                break
            h = times[k + 1] - t
            tau = fresh(D[0])
            q_m, dq_m = plant_rk4(c_pm, q_m, dq_m, tau_m, h, substeps)
            q, dq = plant_rk4(c_p, q, dq, tau, h, substeps)
        return times.size, 0, 0

    @register_jitable
    def recorded_loop(PL: Any, PF: Any, S: Any, c_m: Any, c: Any, c_p: Any, rec: Array,
                      q: Array, dq: Array, times: Array, substeps: int, thr: float,
                      bound: float, out: Array, theta_out: Array) -> tuple[int, int, int]:
        """:func:`sampled_loop` with a recorded leader: no leader plant, no tracker.

        ``rec`` is :func:`armsync.recording.hold.leader_arrays`: at tick ``k`` the
        follower side has ``rec[0, k]`` (the latest sample), the signals record
        ``rec[1, k]``, ``rec[2, k]`` as ``q_m``, ``dq_m``; ``tau_m`` is NaN (none is
        applied); ``x_d`` is still the path's. Returns ``(filled, code, arm)``.
        """
        n = len(q)
        D = np.empty((10, n))
        none = np.full(rec.shape[2], np.nan)  # tau_m: the leader's joints (n_m)
        sign = np.zeros(3)  # det J of leader, virtual, follower at the previous sample
        for k in range(times.size):
            t = times[k]
            q_m, dq_m = rec[1, k], rec[2, k]
            code, arm = check_arms(c_m, c_p, q_m, dq_m, q, dq, thr, bound, sign)
            if code != 0:
                return k, code, arm
            x_d, dx_d, _ = desired(PL, t, -1)
            dx_m = mv(kinematics(c_m, q_m)[1], dq_m)
            code = step_and_record(PF, S, t, c_m, c, rec[0, k], q_m, dq_m, q, dq, x_d, dx_d,
                                   dx_m, none, D, out[k], theta_out[k], thr, bound, sign)
            if code != 0:
                return k, code, 1
            if k == times.size - 1:
                break
            q, dq = plant_rk4(c_p, q, dq, fresh(D[0]), times[k + 1] - t, substeps)
        return times.size, 0, 0

    return Loop(leader_command, follower_side, controller_step, command, plant_accel,
                plant_rk4, rhs, signals_at, sampled_loop, desired, recorded_loop)


#: The loop of the numpy path: any ArmModel objects as the arms' parameters.
NUMPY_LOOP = make_loop(arm_kinematics, arm_dynamics, arm_joint_dynamics, arm_singularity)
