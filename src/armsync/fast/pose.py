"""The 6-DOF controller step of URDF arms in pose coordinates, compiled with numba.

Pinocchio computes the joint-space terms in the fewest calls
(:meth:`~armsync.models.pinocchio_arm.PinocchioArm.raw_terms`); everything after that,
the pose coordinates (:mod:`armsync.models.pose`), the operational-space transform
(:func:`armsync.opspace.opspace_from_joint`) and the laws
(:func:`armsync.control.sync.sync_law`), runs here in one compiled call. Nothing here is
a law: it composes and compiles the functions the numpy path calls.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numba.extending import register_jitable

from armsync.control.safety import (
    all_finite,
    enter_safe_mode,
    safe_state,
    safe_stop_torque,
    singular_reason,
    watchdog,
)
from armsync.control.sync import (
    LAW_RAN,
    NON_FINITE,
    SAFE_STOP,
    advance_virtual,
    store_virtual,
    sync_law,
    write_diagnostics,
)
from armsync.linalg import mv, put
from armsync.models.base import Array
from armsync.models.pose import pose_jacobian, pose_of, pose_terms
from armsync.opspace import opspace_from_joint

jit = numba.njit(cache=True, nogil=True)


@jit
def virtual_position(s, t, out):  # noqa: ANN001, ANN201
    """``q_v`` at ``t`` (forward Euler of (10) from the last sample) into ``out``."""
    put(out, advance_virtual(s, t)[0])


@register_jitable
def _terms_step(P, s, t, R_ref_m, R_ref, H_m, H_v, J6_v, H, J6, dJ6, M, armature, C, F, g, dq,  # noqa: ANN001, ANN202, E501
                dx_m, D):
    """One controller sample from Pinocchio's frame and joint-space terms.

    ``P``, ``s`` are the follower and state records (elements, written through);
    ``H_v``, ``J6_v`` are the leader's at ``q_v(t)`` (:func:`virtual_position`); ``M``
    is ``crba``'s, ``armature`` its diagonal addition. Writes the new state into ``s``
    and the diagnostics rows (:data:`armsync.control.sync.DIAGNOSTICS`) into ``D``.
    """
    q_v, z = advance_virtual(s, t)
    M = M.copy()
    for i in range(len(armature)):
        M[i, i] += armature[i]
    x_m = pose_of(H_m, R_ref_m)
    x_v = pose_of(H_v, R_ref_m)
    J_v = pose_jacobian(J6_v, x_v[3:], R_ref_m)
    x, J, dJ = pose_terms(H, J6, dJ6, dq, R_ref)
    M_x, C_x, F_x, g_x, _ = opspace_from_joint(M, C, F, g, J, dJ, P["dls_threshold"])
    dx = mv(J, dq)
    tau, dq_v, dz, dx_v, e_v, e, sv, _, _ = sync_law(P, q_v, z, x_m, x_v, J_v, x, dx, J, M_x,
                                                     C_x, F_x, g_x, dx_m)
    store_virtual(s, t, q_v, z, dq_v, dz, s["dtheta"])  # no adaptive law here (backend)
    write_diagnostics(D, tau, x_m, x_v, dx_v, e_v, z, x, dx, e, sv)


@jit
def terms_step(P, s, t, R_ref_m, R_ref, H_m, H_v, J6_v, H, J6, dJ6, M, armature, C, F, g, dq,  # noqa: ANN001, ANN201, E501
               dx_m, D):
    """:func:`_terms_step` for record elements (the loops of the simulator)."""
    _terms_step(P, s, t, R_ref_m, R_ref, H_m, H_v, J6_v, H, J6, dJ6, M, armature, C, F, g, dq,
                dx_m, D)


@jit
def command_begin(S, W, t, q_m, present, q, timeout, q_v_out):  # noqa: ANN001, ANN201
    """The watchdog takes the leader sample; ``q_v(t)`` into ``q_v_out``.

    Returns ``(run_law, entered_safe_mode)``.
    """
    run, entered = watchdog(W[0], t, q_m, present, q, timeout)
    put(q_v_out, advance_virtual(S[0], t)[0])
    return run, entered


@register_jitable
def pose_singularity_measure(J6, H, R_ref):  # noqa: ANN001, ANN201
    """A pose arm's singularity measure from its Jacobian ``J6`` and placement ``H``.

    ``min(sigma_min(J6), |cos beta|)``, ``beta`` the pitch of the pose coordinates
    (:meth:`armsync.models.pinocchio_arm.PinocchioArm.singularity_measure` for
    ``pose-zyx``, from the terms one sample computes anyway).
    """
    s = np.linalg.svd(np.ascontiguousarray(J6))[1][-1]  # numba: no compute_uv
    return min(s, abs(np.cos(pose_of(H, R_ref)[4])))


@jit
def command_end(PF, S, W, t, threshold, R_ref_m, R_ref, H_m, H_v, J6_v, H, J6, dJ6, M,  # noqa: ANN001, ANN201, E501
                armature, C, F, g, dq, dx_m, D):
    """The singular-configuration stop, then :func:`_terms_step` on record arrays.

    Returns :data:`~armsync.control.sync.SAFE_STOP` when the follower's ``q`` or the
    virtual manipulator's ``q_v`` is singular (safe mode entered in ``W``, nothing else
    written), else :data:`~armsync.control.sync.LAW_RAN` or ``NON_FINITE``.
    """
    if threshold > 0.0:  # 0 checks nothing
        reason = singular_reason(pose_singularity_measure(J6, H, R_ref),
                                 pose_singularity_measure(J6_v, H_v, R_ref_m), threshold)
        if reason != 0:
            enter_safe_mode(W[0], t, reason)
            return SAFE_STOP
    _terms_step(PF[0], S[0], t, R_ref_m, R_ref, H_m, H_v, J6_v, H, J6, dJ6, M, armature, C, F,
                g, dq, dx_m, D)
    return LAW_RAN if all_finite(D[0]) else NON_FINITE


@jit
def _pose_reason(J6, H, R_ref, J6_v, H_v, R_ref_m, threshold):  # noqa: ANN001, ANN202
    return singular_reason(pose_singularity_measure(J6, H, R_ref),
                           pose_singularity_measure(J6_v, H_v, R_ref_m), threshold)


def singular_check(S: Any, t: float, lead: Any, fol: Any, q: Array, threshold: float) -> int:
    """Why ``q`` or ``q_v(t)`` is singular (:data:`armsync.control.safety.REASONS`), or 0.

    The check of :func:`command_end` for a call without the laws' terms (``law_step``):
    two Pinocchio calls and the measures compiled. ``S`` is a one-element record array.
    """
    q_v = np.empty(len(q))
    virtual_position(S[0], t, q_v)
    H_v, J6_v = lead.raw_placement_jacobian(q_v)
    H, J6 = fol.raw_placement_jacobian(q)
    reason: Any = _pose_reason
    return int(reason(np.asarray(J6), np.asarray(H), fol.reference_rotation, np.asarray(J6_v),
                      np.asarray(H_v), lead.reference_rotation, threshold))


def _pinocchio_terms(lead: Any, fol: Any, q_m: Array, q_v: Array, q: Array, dq: Array
                     ) -> tuple[Array, ...]:
    """Every Pinocchio quantity of one sample, in the order :func:`_terms_step` takes them.

    The fewest calls: the leader's placement at ``q_m``, its placement and Jacobian at
    ``q_v``, the follower's terms in one pass (``crba``'s ``M`` and the armature).
    """
    H_v, J6_v = lead.raw_placement_jacobian(q_v)
    H, J6, dJ6, M, C, g = fol.raw_terms(q, dq)
    return (lead.reference_rotation, fol.reference_rotation, lead.raw_placement(q_m), H_v,
            J6_v, H, J6, dJ6, M, fol.armature_vector, C, fol.friction_matrix(q), g)


def controller_step(P: Any, s: Any, t: float, lead: Any, fol: Any, q_m: Array, q: Array,
                    dq: Array, dx_m: Array, D: Array) -> None:
    """The controller sample of :func:`armsync.control.sync.make_follower_side`'s form.

    Pinocchio's terms in the fewest calls, then :func:`terms_step`, one compiled call.
    """
    q_v = np.empty(len(q))
    virtual_position(s, t, q_v)
    step: Any = terms_step
    step(P, s, t, *_pinocchio_terms(lead, fol, q_m, q_v, q, dq), dq, dx_m, D)


def command(P: Any, S: Any, W: Any, t: float, lead: Any, fol: Any, q_m: Array, present: bool,
            q: Array, dq: Array, dx_m: Array, timeout: float, damping: float,
            threshold: float, D: Array) -> tuple[int, bool]:
    """:func:`armsync.control.sync.make_command`'s ``command`` for 6-DOF pose arms.

    ``P``, ``S``, ``W`` are one-element record arrays. Two compiled calls around the
    fewest Pinocchio calls: the watchdog and ``q_v(t)``, then the singular-configuration
    stop, the laws and the check (the same sequence as the composed ``command``, with the
    Pinocchio calls in between).
    """
    q_v = np.empty(len(q))
    run, entered = command_begin(S, W, t, q_m, present, q, timeout, q_v)
    if run:
        terms = _pinocchio_terms(lead, fol, W[0]["last_qm"], q_v, q, dq)
        end: Any = command_end
        code = end(P, S, W, t, threshold, *terms, dq, dx_m, D)
        if code != SAFE_STOP:
            return code, entered
        entered = True  # a singular configuration: safe mode begins here
    q_s, dq_s, ok = safe_state(W[0], q, dq)  # waiting for the first sample, or safe mode
    g = fol.gravity(q_s) if ok else np.full(len(q), np.nan)
    put(D[0], safe_stop_torque(g, dq_s, damping))
    return (SAFE_STOP if ok and all_finite(D[0]) else NON_FINITE), entered


@jit
def _pose_terms(H, J6, dJ6, dq, R_ref):  # noqa: ANN001, ANN202
    return pose_terms(H, J6, dJ6, dq, R_ref)


@jit
def _pose_kinematics(H, J6, R_ref):  # noqa: ANN001, ANN202
    x = pose_of(H, R_ref)
    return x, pose_jacobian(J6, x[3:], R_ref)


def kinematics(arm: Any, q: Array) -> tuple[Array, Array]:
    """``(x, J)`` of a pose arm: two Pinocchio calls, the pose coordinates compiled."""
    H, J6 = arm.raw_placement_jacobian(q)
    return _pose_kinematics(H, J6, arm.reference_rotation)


def dynamics(arm: Any, q: Array, dq: Array) -> tuple[Array, ...]:
    """``(x, J, dJ, M, C, F, g)`` of a pose arm: Pinocchio in one pass, the pose compiled."""
    H, J6, dJ6, M, C, g = arm.raw_terms(q, dq)
    x, J, dJ = _pose_terms(H, J6, dJ6, np.ascontiguousarray(dq), arm.reference_rotation)
    return x, J, dJ, M + np.diag(arm.armature_vector), C, arm.friction_matrix(q), g
