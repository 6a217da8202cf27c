r"""One sample of the follower side, composed once from the laws: (8)-(11), (19), (21)-(28).

:func:`sync_law` takes the kinematic and dynamic terms of the arms (from any model:
closed form, Pinocchio) and the virtual manipulator's state, and returns the
follower's torque, the state derivative and the diagnostics. :func:`make_controller_step`
composes it with a model's term functions and the forward-Euler update of (10)-(11)
into one controller sample; the numpy path calls the result as it is, and
:mod:`armsync.fast` compiles the very same function with numba. The other leader-velocity
sources (:mod:`armsync.control.estimators`) are composed once too:
:func:`make_source_step` (estimator and follower law; the simulator's realistic loop) and
:func:`make_source_command` (that step behind the safety layer; the controller).

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from numba.extending import register_jitable

from armsync.control.adaptive import adaptive_law, advance_estimate, joint_reference
from armsync.control.estimators import estimator_update
from armsync.control.follower import (
    ADAPTIVE,
    clamp_to_reach,
    follower_law,
    nullspace_completion,
    reference_acceleration,
)
from armsync.control.safety import (
    all_finite,
    enter_safe_mode,
    safe_state,
    safe_stop_torque,
    singular_reason,
    watchdog,
)
from armsync.control.virtual import virtual_euler, virtual_law, virtual_posture
from armsync.linalg import add, as_array, fresh, mv, put, same, scale, sub
from armsync.models.base import Array, arm_regressor
from armsync.models.mapping import map_reference
from armsync.models.opspace import is_square, joint_torque, opspace_from_joint

#: Codes of ``command``: the laws ran, the safe stop ran, the laws' torque is not finite.
LAW_RAN, SAFE_STOP, NON_FINITE = 0, 1, 2
#: Rows of the diagnostics array a controller sample writes, in order.
DIAGNOSTICS = ("tau", "x_m", "x_v", "dx_v", "e_v", "z", "x", "dx", "e", "s")


@register_jitable
def sync_law(P: Any, q_v: Array, z: Array, x_m: Array, x_v: Array, J_v: Array, x: Array,
             dx: Array, J: Array, M_x: Array, C_x: Array, F_x: Array, g_x: Array,
             dx_m: Array) -> tuple[Array, Array, Array, Array, Array, Array, Array, Array,
                                   Array]:
    """The virtual manipulator and the follower law at one instant (pure, compiled).

    ``P`` is the follower record (:func:`armsync.control.params.follower_params`);
    ``dx_m`` (the true leader velocity) is read only by the ``oracle-ff`` law. The
    reference is mapped into the follower's space by
    :func:`~armsync.models.mapping.map_reference` (identity without ``[mapping]``).
    Returns ``(tau, dq_v, dz, dx_v, e_v, e, s, dy_v, ddy_v)``: the torque of (28) and
    the reference of (22)-(24) that the adaptive law maps to joint space.
    """
    L1, L2 = P["L1"], P["L2"]
    dq_v, dz, dx_v, e_v = virtual_law(x_v, J_v, x_m, z, L1, L2, P["dls_threshold"],
                                      P["pinv_damping"])
    a_ref = reference_acceleration(e_v, z, dx_v, dx_m, L1, L2, P["ref_law"])
    tau, e, s, dy_v, ddy_v = reference_law(P, x_v, dx_v, a_ref, x, dx, J, M_x, C_x, F_x, g_x)
    return tau, dq_v, dz, dx_v, e_v, e, s, dy_v, ddy_v


@register_jitable
def reference_law(P: Any, x_ref: Array, v_ref: Array, a_ref: Array, x: Array, dx: Array,
                  J: Array, M_x: Array, C_x: Array, F_x: Array, g_x: Array
                  ) -> tuple[Array, Array, Array, Array, Array]:
    """The follower law (21)-(28) on a reference in the leader's space (pure, compiled).

    ``(x_ref, v_ref, a_ref)``: the virtual manipulator's (:func:`sync_law`) or another
    velocity source's (:mod:`armsync.control.estimators`). It is mapped into the
    follower's space (``[mapping]``), clamped to the follower's reach (a safety option;
    off, it is as is), and followed; returns ``(tau, e, s, dy, ddy)``: the joint torque of
    (28) (before a redundant follower's null-space completion) and the reference of
    (22)-(24).
    """
    y, dy0, a = map_reference(P, x_ref, v_ref, a_ref)  # into the follower's space
    x_t, dx_t = clamp_to_reach(y, dy0, P["r_lo"], P["r_hi"])  # safety option, off = as is
    tau_x, e, _, s, dy, ddy = follower_law(x, dx, M_x, C_x, F_x, g_x, x_t, dx_t, a,
                                           P["Lambda"], P["K_p"], P["K_d"], P["use_F"])
    return joint_torque(J, tau_x), e, s, dy, ddy


def make_reference_side(dynamics: Callable[..., Any]) -> Callable[..., Any]:
    """``reference_side(P, c, q, dq, x_ref, v_ref, a_ref) -> (tau, e, s, x, dx)``.

    The follower side on another velocity source's reference: the follower's terms, the
    operational-space transform, :func:`reference_law` and a redundant follower's
    null-space completion, as :func:`make_side` composes them for the virtual
    manipulator; ``x``, ``dx = J dq`` are the follower's coordinates at ``(q, dq)``.
    """

    @register_jitable
    def reference_side(P: Any, c: Any, q: Array, dq: Array, x_ref: Array, v_ref: Array,
                       a_ref: Array) -> tuple[Array, Array, Array, Array, Array]:
        x, J, dJ, M, C, F, g = dynamics(c, q, dq)
        M_x, C_x, F_x, g_x, J_inv = opspace_from_joint(M, C, F, g, J, dJ, P["dls_threshold"])
        dx = mv(J, dq)
        tau, e, s, _, _ = reference_law(P, x_ref, v_ref, a_ref, x, dx, J, M_x, C_x, F_x, g_x)
        return posture(P, tau, J, J_inv, dJ, M_x, C, F, q, dq, g), e, s, x, dx

    posture = make_posture(as_array)  # one type from both branches, whatever the arm family
    return reference_side


def make_posture(vec: Callable[..., Any]) -> Callable[..., Any]:
    """``posture(P, tau, J, J_inv, dJ, M_x, C, F, q, dq, g)``: a redundant follower's torque.

    ``tau`` of (28) completed for a redundant follower (:func:`~armsync.control.follower.
    nullspace_completion`; ``J`` square: ``tau`` itself), both branches through ``vec``
    (:func:`~armsync.linalg.as_array`: the square and the redundant branch give one type
    in compiled code whose Jacobians are arrays of any size; :func:`~armsync.linalg.same`:
    the laws' own type, tuples for the unrolled two-link code).
    """

    @register_jitable
    def posture(P: Any, tau: Array, J: Array, J_inv: Array, dJ: Array, M_x: Array,
                C: Array, F: Array, q: Array, dq: Array, g: Array) -> Array:
        if is_square(J):
            return vec(tau)
        return vec(nullspace_completion(P, tau, J, J_inv, dJ, M_x, C, F, q, dq, g))

    return posture


def make_source_step(dynamics: Callable[..., Any]
                     ) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """``(follow_reference, source_step)``: another velocity source's sample, composed once.

    ``follow_reference(P, c, q, dq, x_ref, v_ref, a_ref, x_m, D)`` is
    :func:`make_reference_side`'s follower side on the reference ``(x_ref, v_ref,
    a_ref)``, its :data:`DIAGNOSTICS` written into ``D`` as the virtual manipulator's
    are: ``x_v``, ``dx_v`` rows hold ``x_ref``, ``v_ref``; ``e_v = x_ref - x_m``; ``z``
    zeros (no integral state). ``source_step(P, E, t, c, x_link, x_m, q, dq, dx_m, D)``
    is one sample of an estimator source: :func:`~armsync.control.estimators.estimator_update`
    of the record ``E`` on the leader position ``x_link`` received (held) at ``t``
    (``dx_m``, the true leader velocity, read by the ``oracle`` only), then
    ``follow_reference``. Neither has a watchdog: the simulator's realistic loop calls
    them as they are; :func:`make_source_command` puts the safety layer around the step.
    """
    reference_side = make_reference_side(dynamics)

    @register_jitable
    def follow_reference(P: Any, c: Any, q: Array, dq: Array, x_ref: Array, v_ref: Array,
                         a_ref: Array, x_m: Array, D: Array) -> None:
        tau, e, s, x, dx = reference_side(P, c, q, dq, x_ref, v_ref, a_ref)
        write_diagnostics(D, tau, x_m, x_ref, v_ref, sub(x_ref, x_m), sub(x_ref, x_ref), x,
                          dx, e, s)

    @register_jitable
    def source_step(P: Any, E: Any, t: float, c: Any, x_link: Array, x_m: Array, q: Array,
                    dq: Array, dx_m: Array, D: Array) -> None:
        x_ref, v_ref, a_ref = estimator_update(E, t, x_link, dx_m)
        follow_reference(P, c, q, dq, x_ref, v_ref, a_ref, x_m, D)

    return follow_reference, source_step


@register_jitable
def write_diagnostics(D: Array, tau: Array, x_m: Array, x_v: Array, dx_v: Array, e_v: Array,
                      z: Array, x: Array, dx: Array, e: Array, s: Array) -> None:
    """One sample's :data:`DIAGNOSTICS` into the rows of ``D``, in that order."""
    put(D[0], tau)
    put(D[1], x_m)
    put(D[2], x_v)
    put(D[3], dx_v)
    put(D[4], e_v)
    put(D[5], z)
    put(D[6], x)
    put(D[7], dx)
    put(D[8], e)
    put(D[9], s)


@register_jitable
def advance_virtual(S: Any, t: float) -> tuple[Array, Array]:
    """``(q_v, z)`` at ``t``: forward Euler of (10)-(11) from the last sample, if any."""
    if S["started"]:
        return virtual_euler(S["q_v"], S["z"], S["dq_v"], S["dz"], t - S["t_last"])
    return fresh(S["q_v"]), fresh(S["z"])


@register_jitable
def store_virtual(S: Any, t: float, q_v: Array, z: Array, dq_v: Array, dz: Array,
                  dtheta: Array) -> None:
    """Write the new state of the virtual manipulator (and the estimate's rate) into ``S``."""
    put(S["dtheta"], dtheta)
    put(S["q_v"], q_v)
    put(S["z"], z)
    put(S["dq_v"], dq_v)
    put(S["dz"], dz)
    S["t_last"] = t
    S["started"] = True


def make_terms(kinematics: Callable[..., Any], dynamics: Callable[..., Any]
               ) -> Callable[..., Any]:
    """``terms(c_m, c, q_m, q_v, q, dq) -> (x_m, x_v, J_v, x, J, dJ, M, C, F, g)``.

    Every model quantity one controller sample reads, from the leader's
    ``kinematics(c_m, q) -> (x, J)`` and the follower's ``dynamics(c, q, dq) -> (x, J,
    dJ, M, C, F, g)``: the leader's coordinates at the measured ``q_m`` (only the measured
    joint positions reach this side), its coordinates and Jacobian at the virtual
    manipulator's ``q_v``, the follower's terms at ``(q, dq)``.
    """

    @register_jitable
    def terms(c_m: Any, c: Any, q_m: Array, q_v: Array, q: Array, dq: Array
              ) -> tuple[Array, ...]:
        x_m = kinematics(c_m, q_m)[0]
        x_v, J_v = kinematics(c_m, q_v)
        x, J, dJ, M, C, F, g = dynamics(c, q, dq)
        return x_m, x_v, J_v, x, J, dJ, M, C, F, g

    return terms


def make_side(terms: Callable[..., Any], regressor: Callable[..., Any] | None = arm_regressor,
              arrays: bool = False) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """``(follower_side, controller_step)``: the follower side composed once, on ``terms``.

    ``terms`` is :func:`make_terms`' form: the arm family's part (closed-form terms of
    two-link arms, Pinocchio's through the model objects, or Pinocchio's computed before
    a compiled call: :mod:`armsync.fast.pose`). ``regressor(c, q, dq, v, a) -> (Y,
    known)`` is the follower's, for the adaptive law (:mod:`armsync.control.adaptive`);
    ``None`` composes the side without it (the backend then refuses ``law = "adaptive"``).
    ``arrays``: the torque and the copy's rate are arrays whatever the shapes (compiled
    code whose Jacobians are arrays of any size, :mod:`armsync.fast.pose`: the square
    and the redundant branches then give one type); otherwise they keep the type the
    laws give (tuples for the unrolled two-link code).

    ``follower_side(P, c_m, c, q_m, q_v, z, q, dq, dx_m, theta)`` is :func:`sync_law`
    with the arms' terms at this state, the null-space term of a redundant leader's copy,
    (A1)-(A2) with the estimate ``theta`` for ``law = "adaptive"``, and a redundant
    follower's null-space completion; it returns ``(tau, dq_v, dz, x_m, x_v, dx_v, e_v,
    x, dx, e, s, dtheta)``. ``controller_step(P, S, t, c_m, c, q_m, q, dq, dx_m, D)`` is
    one sample: forward Euler of (10)-(11) and (A2) to ``t``, then ``follower_side``; the
    new state goes into the record ``S`` and the rows :data:`DIAGNOSTICS` into ``D``
    (shape ``(10, n)``).
    """
    adaptive = regressor is not None

    @register_jitable
    def adapt(P: Any, c: Any, q: Array, dq: Array, J: Array, J_inv: Array, dJ: Array,
              dy_v: Array, ddy_v: Array, s: Array, e: Array, theta: Array, tau: Array
              ) -> tuple[Array, Array]:
        if P["law"] == ADAPTIVE:  # (A1)-(A2) in place of Eq. 28
            dq_r, ddq_r = joint_reference(J_inv, dJ, dy_v, ddy_v)
            Y, known = regressor(c, q, dq, dq_r, ddq_r)  # type: ignore[misc]
            return adaptive_law(P, Y, known, theta, J, J_inv, s, e)
        return tau, scale(0.0, theta)

    @register_jitable
    def fixed(P: Any, c: Any, q: Array, dq: Array, J: Array, J_inv: Array, dJ: Array,
              dy_v: Array, ddy_v: Array, s: Array, e: Array, theta: Array, tau: Array
              ) -> tuple[Array, Array]:
        return tau, scale(0.0, theta)  # the estimate stays at theta_0

    law = adapt if adaptive else fixed

    vec = as_array if arrays else same

    @register_jitable
    def copy_rate(P: Any, J_v: Array, dq_v: Array, q_v: Array, q_m: Array) -> Array:
        if not is_square(J_v):  # a redundant leader: its copy stays near q_m (null space)
            return vec(add(dq_v, virtual_posture(J_v, q_v, q_m, P["pinv_damping"],
                                                 P["v_ns_gain"])))
        return vec(dq_v)

    posture = make_posture(vec)

    @register_jitable
    def follower_side(P: Any, c_m: Any, c: Any, q_m: Array, q_v: Array, z: Array,
                      q: Array, dq: Array, dx_m: Array, theta: Array) -> tuple[Array, ...]:
        x_m, x_v, J_v, x, J, dJ, M, C, F, g = terms(c_m, c, q_m, q_v, q, dq)
        M_x, C_x, F_x, g_x, J_inv = opspace_from_joint(M, C, F, g, J, dJ, P["dls_threshold"])
        dx = mv(J, dq)
        tau, dq_v, dz, dx_v, e_v, e, s, dy_v, ddy_v = sync_law(P, q_v, z, x_m, x_v, J_v, x,
                                                               dx, J, M_x, C_x, F_x, g_x, dx_m)
        dq_v = copy_rate(P, J_v, dq_v, q_v, q_m)  # n_m > m: the copy's null space
        tau, dtheta = law(P, c, q, dq, J, J_inv, dJ, dy_v, ddy_v, s, e, theta, tau)
        tau = posture(P, tau, J, J_inv, dJ, M_x, C, F, q, dq, g)  # n > m: null space
        return tau, dq_v, dz, x_m, x_v, dx_v, e_v, x, dx, e, s, dtheta

    @register_jitable
    def controller_step(P: Any, S: Any, t: float, c_m: Any, c: Any, q_m: Array, q: Array,
                        dq: Array, dx_m: Array, D: Array) -> None:
        q_v, z = advance_virtual(S, t)
        if P["law"] == ADAPTIVE:  # the other laws leave theta at theta_0
            advance_estimate(P, S, t)
        out = follower_side(P, c_m, c, q_m, q_v, z, q, dq, dx_m, S["theta"])
        store_virtual(S, t, q_v, z, out[1], out[2], out[11])
        write_diagnostics(D, out[0], out[3], out[4], out[5], out[6], z, out[7], out[8],
                          out[9], out[10])

    return follower_side, controller_step


def make_follower_side(kinematics: Callable[..., Any], dynamics: Callable[..., Any],
                       step_override: Callable[..., Any] | None = None,
                       regressor: Callable[..., Any] | None = arm_regressor,
                       arrays: bool = False
                       ) -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """``(follower_side, controller_step, command)`` for arms described by these functions.

    ``kinematics(c_m, q) -> (x, J)`` is the leader's (for ``x_m`` and the virtual
    manipulator); ``dynamics(c, q, dq) -> (x, J, dJ, M, C, F, g)`` the follower's.
    ``c_m``, ``c`` are whatever those functions need (a coefficient array for compiled
    closed-form arms, a model object for the numpy path). ``follower_side`` and
    ``controller_step`` are :func:`make_side`'s on :func:`make_terms` of them.
    ``step_override`` replaces that sample by another implementation of the same form
    (the fused URDF step: the same composition on Pinocchio's terms; Python only).
    ``regressor``, ``arrays``: :func:`make_side`'s.

    ``command(P, S, W, t, c_m, c, q_m, present, q, dq, dx_m, timeout, damping, D)`` is
    the sample behind the safety layer of :mod:`armsync.control.safety`: the watchdog
    record ``W`` takes the leader sample (``present`` false: none arrived), the laws run
    on the held sample, or the safe stop does. It returns ``(code, entered)``: code
    :data:`LAW_RAN`, :data:`SAFE_STOP` or :data:`NON_FINITE` (the torque in ``D[0]`` is
    not finite and must not be sent); ``entered``: safe mode began at this call.
    """
    follower_side, controller_step = make_side(make_terms(kinematics, dynamics), regressor,
                                               arrays)
    step = controller_step if step_override is None else step_override
    guarded = make_command(dynamics, step, never_singular)

    @register_jitable
    def command(P: Any, S: Any, W: Any, t: float, c_m: Any, c: Any, q_m: Array,
                present: bool, q: Array, dq: Array, dx_m: Array, timeout: float,
                damping: float, D: Array) -> tuple[int, bool]:
        # no singularity check: the simulator stops a singular run itself
        return guarded(P, S, W, t, c_m, c, q_m, present, q, dq, dx_m, timeout, damping, 0.0,
                       D)

    return follower_side, controller_step, command


@register_jitable
def never_singular(c: Any, q: Array) -> float:
    """A singularity measure that never stops: the check of a ``command`` without one."""
    return math.inf


def make_singularity_check(singularity: Callable[..., Any]) -> Callable[..., Any]:
    """``check(S, t, c_m, c, q, threshold) -> reason`` for arms with this measure.

    ``singularity(c, q) -> float`` is the arms' measure (``singularity_measure``). The
    reason (:func:`armsync.control.safety.singular_reason`) is that of the measured
    follower ``q`` and of the virtual manipulator's ``q_v`` at ``t`` (the leader's
    measure, forward Euler of (10) from the last sample, as the step will take it);
    ``S`` is not written.
    """

    @register_jitable
    def check(S: Any, t: float, c_m: Any, c: Any, q: Array, threshold: float) -> int:
        return singular_reason(singularity(c, q), singularity(c_m, advance_virtual(S, t)[0]),
                               threshold)

    return check


def make_command(dynamics: Callable[..., Any], step: Callable[..., Any],
                 singularity: Callable[..., Any]) -> Callable[..., Any]:
    """The controller sample behind the safety layer, with the singular-configuration stop.

    ``command(P, S, W, t, c_m, c, q_m, present, q, dq, dx_m, timeout, damping, threshold,
    D) -> (code, entered)``: the watchdog takes the leader sample; when the laws would
    run and the measure (``singularity(c, q)``, of the follower's ``q`` or of the
    virtual manipulator's ``q_v``) is below ``threshold`` (``> 0``; ``0`` checks nothing),
    safe mode is entered before any law divides; then the safe stop, or ``step`` (the
    sample of :func:`make_follower_side`'s form). The codes are those of
    :func:`make_follower_side`'s ``command``.
    """
    return make_guarded(dynamics, step, make_singularity_check(singularity))


def make_guarded(dynamics: Callable[..., Any], step: Callable[..., Any],
                 check: Callable[..., Any]) -> Callable[..., Any]:
    """:func:`make_command`'s ``command`` on any sample ``step`` and singularity ``check``.

    ``check(S, t, c_m, c, q, threshold) -> reason`` (:func:`make_singularity_check`'s
    form; 0: none) runs before ``step(P, S, t, c_m, c, q_m_held, q, dq, dx_m, D)``;
    ``S`` is the step's own record (the virtual manipulator's, or an estimator's).
    """

    @register_jitable
    def command(P: Any, S: Any, W: Any, t: float, c_m: Any, c: Any, q_m: Array,
                present: bool, q: Array, dq: Array, dx_m: Array, timeout: float,
                damping: float, threshold: float, D: Array) -> tuple[int, bool]:
        run, entered = watchdog(W, t, q_m, present, q, timeout)
        if run and threshold > 0.0:
            reason = check(S, t, c_m, c, q, threshold)
            if reason != 0:
                entered = enter_safe_mode(W, t, reason)
                run = False
        if not run:  # waiting for the first sample, or safe mode
            q_s, dq_s, ok = safe_state(W, q, dq)
            put(D[0], safe_stop_torque(dynamics(c, q_s, dq_s)[6], dq_s, damping))
            return (SAFE_STOP if ok and all_finite(D[0]) else NON_FINITE), entered
        step(P, S, t, c_m, c, W["last_qm"], q, dq, dx_m, D)
        return (LAW_RAN if all_finite(D[0]) else NON_FINITE), entered

    return command


def make_follower_check(singularity: Callable[..., Any]) -> Callable[..., Any]:
    """``check(E, t, c_m, c, q, threshold) -> reason``: the follower's ``q`` only.

    :func:`make_singularity_check`'s form for a source without a virtual manipulator
    (``E`` is not read): :data:`~armsync.control.safety.SINGULAR_FOLLOWER` when
    ``singularity(c, q)`` is below ``threshold``, else 0.
    """

    @register_jitable
    def check(E: Any, t: float, c_m: Any, c: Any, q: Array, threshold: float) -> int:
        return singular_reason(singularity(c, q), math.inf, threshold)

    return check


def make_source_command(kinematics: Callable[..., Any], dynamics: Callable[..., Any],
                        singularity: Callable[..., Any]
                        ) -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """``(command, sample, check)``: an estimator source in the embeddable controller.

    ``sample(P, E, t, c_m, c, q_m, q, dq, dx_m, D)`` is :func:`make_source_step`'s
    ``source_step`` on the leader's coordinates ``x_m = kinematics(c_m, q_m)[0]`` of the
    (held) sample ``q_m``, with ``e_v = x_ref - x_m``. ``command(P, E, W, t, c_m, c, q_m,
    present, q, dq, dx_m, timeout, damping, threshold, D) -> (code, entered)`` is that
    sample behind the same safety layer as the virtual manipulator's :func:`make_command`
    (watchdog, held sample, safe stop ``g - d dq``, :data:`NON_FINITE`), with the
    follower-only singular-configuration stop ``check`` (:func:`make_follower_check`):
    there is no ``q_v``. ``E`` is the estimator record
    (:func:`~armsync.control.estimators.new_estimator`).
    """
    source_step = make_source_step(dynamics)[1]

    @register_jitable
    def sample(P: Any, E: Any, t: float, c_m: Any, c: Any, q_m: Array, q: Array, dq: Array,
               dx_m: Array, D: Array) -> None:
        x_m = kinematics(c_m, q_m)[0]
        source_step(P, E, t, c, x_m, x_m, q, dq, dx_m, D)

    check = make_follower_check(singularity)
    return make_guarded(dynamics, sample, check), sample, check
