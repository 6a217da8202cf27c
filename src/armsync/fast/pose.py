"""The controller step of URDF arms in rows of the pose, compiled with numba, any n and m.

Pinocchio computes the joint-space and frame terms in the fewest calls
(:meth:`~armsync.models.pinocchio_arm.PinocchioArm.raw_terms`); everything after that,
the operational coordinates (rows of the pose, :mod:`armsync.models.pose`), the
operational-space transform and the laws, runs in one compiled call: the follower side
composed by :func:`armsync.control.sync.make_side`, on :func:`raw_terms`, which reads the
Pinocchio quantities from two bundles (tuples of arrays) instead of calling a model.
Nothing here is a law, and nothing composes the laws a second time: the arm family
supplies only its term function. Any ``n`` and ``m`` (``n >= m``): a redundant leader's
copy and a redundant follower's null space are the composition's own. An estimator
velocity source (:func:`source_command`) is :func:`armsync.control.sync.make_source_step`'s
step on the follower's bundle (:func:`bundle_dynamics`) and the leader's placement at the
held sample.

The bundles, computed before the compiled call (:func:`leader_bundle`,
:func:`follower_bundle`)::

    c_m = (R_ref_m, rows_m, H_m, H_v, J6_v)      the leader at q_m and at q_v(t)
    c   = (R_ref, rows, H, J6, dJ6, M, armature, C, F, g)   the follower at (q, dq)

and for an estimator source the leader at the held sample only,
``c_m = (R_ref_m, rows_m, H_m)`` (:func:`source_leader_bundle`).
"""

from __future__ import annotations

import math
import weakref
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
    make_side,
    make_source_step,
)
from armsync.fast.bound import bound_entry
from armsync.linalg import put
from armsync.models.base import Array
from armsync.models.pose import (
    coordinate_kinematics,
    coordinate_singularity,
    coordinate_terms,
    coordinates_of,
)

jit = numba.njit(cache=True, nogil=True)


@register_jitable
def bundle_dynamics(c, q, dq):  # noqa: ANN001, ANN201
    """``(x, J, dJ, M, C, F, g)`` of the follower from its bundle (``dynamics``' form).

    ``M`` is ``crba``'s plus the diagonal armature, as
    :meth:`~armsync.models.pinocchio_arm.PinocchioArm.terms` gives it.
    """
    R_ref, rows, H, J6, dJ6, M, armature, C, F, g = c
    x, J, dJ = coordinate_terms(H, J6, dJ6, dq, R_ref, rows)
    return x, J, dJ, M + np.diag(armature), C, F, g


@register_jitable
def raw_terms(c_m, c, q_m, q_v, q, dq):  # noqa: ANN001, ANN201
    """:func:`armsync.control.sync.make_terms`' form, from the Pinocchio bundles."""
    R_ref_m, rows_m, H_m, H_v, J6_v = c_m
    x_m = coordinates_of(H_m, R_ref_m, rows_m)
    x_v, J_v = coordinate_kinematics(H_v, J6_v, R_ref_m, rows_m)
    x, J, dJ, M, C, F, g = bundle_dynamics(c, q, dq)
    return x_m, x_v, J_v, x, J, dJ, M, C, F, g


#: The follower side on Pinocchio's terms (no adaptive law: its regressor is Pinocchio's).
_, _step = make_side(raw_terms, None, arrays=True)
#: An estimator source's step on the follower's bundle (the realistic loop's composition).
_, _source_step = make_source_step(bundle_dynamics)


@jit
def virtual_position(s, t, out):  # noqa: ANN001, ANN201
    """``q_v`` at ``t`` (forward Euler of (10) from the last sample) into ``out``."""
    put(out, advance_virtual(s, t)[0])


@jit
def terms_step(P, s, t, c_m, c, q_m, q, dq, dx_m, D):  # noqa: ANN001, ANN201
    """One controller sample (record elements ``P``, ``s``; the simulator's loops)."""
    _step(P, s, t, c_m, c, q_m, q, dq, dx_m, D)


@register_jitable
def bundle_reason(c_m, c, threshold):  # noqa: ANN001, ANN201
    """Why the follower's ``q`` or the copy's ``q_v`` is singular (0: neither)."""
    R_ref_m, rows_m, _, H_v, J6_v = c_m
    R_ref, rows, H, J6 = c[0], c[1], c[2], c[3]
    return singular_reason(coordinate_singularity(H, J6, R_ref, rows),
                           coordinate_singularity(H_v, J6_v, R_ref_m, rows_m), threshold)


@jit
def command_begin(S, W, t, q_m, present, q, timeout, q_v_out):  # noqa: ANN001, ANN201
    """The watchdog takes the leader sample; ``q_v(t)`` into ``q_v_out``.

    Returns ``(run_law, entered_safe_mode)``.
    """
    run, entered = watchdog(W[0], t, q_m, present, q, timeout)
    put(q_v_out, advance_virtual(S[0], t)[0])
    return run, entered


@jit
def command_end(PF, S, W, t, threshold, c_m, c, q_m, q, dq, dx_m, D):  # noqa: ANN001, ANN201
    """The singular-configuration stop, then the controller sample, on record arrays.

    Returns :data:`~armsync.control.sync.SAFE_STOP` when the follower's ``q`` or the
    virtual manipulator's ``q_v`` is singular (safe mode entered in ``W``, nothing else
    written), else :data:`~armsync.control.sync.LAW_RAN` or ``NON_FINITE``.
    """
    if threshold > 0.0:  # 0 checks nothing
        reason = bundle_reason(c_m, c, threshold)
        if reason != 0:
            enter_safe_mode(W[0], t, reason)
            return SAFE_STOP
    _step(PF[0], S[0], t, c_m, c, q_m, q, dq, dx_m, D)
    return LAW_RAN if all_finite(D[0]) else NON_FINITE


@jit
def _reason(c_m, c, threshold):  # noqa: ANN001, ANN202
    return bundle_reason(c_m, c, threshold)


#: The compiled entry points bound per pair of arms (follower -> leader -> name -> entry):
#: a pair's bundles have one type, so numba's typing of every argument at every call (a
#: tuple of ten arrays: tens of microseconds) is done once.
_BOUND: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def _bound(name: str, dispatcher: Any, lead: Any, fol: Any, args: tuple[Any, ...]) -> Any:
    """The entry point of ``dispatcher`` for ``args`` of this pair of arms."""
    per_leader = _BOUND.setdefault(fol, weakref.WeakKeyDictionary())
    entries = per_leader.setdefault(lead, {})
    if name not in entries:
        entries[name] = bound_entry(dispatcher, *args)
    return entries[name]


def leader_bundle(lead: Any, q_m: Array, q_v: Array) -> tuple[Array, ...]:
    """``c_m``: the leader's placement at ``q_m``, its placement and Jacobian at ``q_v``."""
    H_m = np.asarray(lead.raw_placement(q_m))
    H_v, J6_v = lead.raw_placement_jacobian(q_v)
    return (lead.reference_rotation, lead.coordinate_rows, H_m, np.asarray(H_v),
            np.asarray(J6_v))


def follower_bundle(fol: Any, q: Array, dq: Array) -> tuple[Array, ...]:
    """``c``: the follower's terms at ``(q, dq)`` in one Pinocchio pass."""
    H, J6, dJ6, M, C, g = fol.raw_terms(q, dq)
    return (fol.reference_rotation, fol.coordinate_rows, np.asarray(H), np.asarray(J6),
            np.asarray(dJ6), np.asarray(M), fol.armature_vector, np.asarray(C),
            fol.friction_matrix(q), np.asarray(g))


def singular_check(S: Any, t: float, lead: Any, fol: Any, q: Array, threshold: float) -> int:
    """Why ``q`` or ``q_v(t)`` is singular (:data:`armsync.control.safety.REASONS`), or 0.

    The check of :func:`command_end` for a call without the laws (``law_step``): the
    Pinocchio terms and the measures compiled. ``S`` is a one-element record array.
    """
    q_v = np.empty(lead.n)
    virtual_position(S[0], t, q_v)
    c_m = leader_bundle(lead, q_v, q_v)
    c = follower_bundle(fol, q, np.zeros(len(q)))
    reason: Any = _reason
    return int(reason(c_m, c, threshold))


def controller_step(P: Any, s: Any, t: float, lead: Any, fol: Any, q_m: Array, q: Array,
                    dq: Array, dx_m: Array, D: Array) -> None:
    """The controller sample of :func:`armsync.control.sync.make_follower_side`'s form.

    Pinocchio's terms in the fewest calls, then :func:`terms_step`, one compiled call.
    """
    q_v = np.empty(lead.n)
    virtual_position(s, t, q_v)
    args = (P, s, t, leader_bundle(lead, q_m, q_v), follower_bundle(fol, q, dq), q_m, q, dq,
            dx_m, D)
    _bound("terms_step", terms_step, lead, fol, args)(*args)


def command(P: Any, S: Any, W: Any, t: float, lead: Any, fol: Any, q_m: Array, present: bool,
            q: Array, dq: Array, dx_m: Array, timeout: float, damping: float,
            threshold: float, D: Array) -> tuple[int, bool]:
    """:func:`armsync.control.sync.make_command`'s ``command`` for URDF arms.

    ``P``, ``S``, ``W`` are one-element record arrays. Two compiled calls around the
    fewest Pinocchio calls: the watchdog and ``q_v(t)``, then the singular-configuration
    stop, the laws and the check (the same sequence as the composed ``command``, with the
    Pinocchio calls in between).
    """
    q_v = np.empty(lead.n)
    run, entered = command_begin(S, W, t, q_m, present, q, timeout, q_v)
    if run:
        q_held = W[0]["last_qm"]
        args = (P, S, W, t, threshold, leader_bundle(lead, q_held, q_v),
                follower_bundle(fol, q, dq), q_held, q, dq, dx_m, D)
        code = _bound("command_end", command_end, lead, fol, args)(*args)
        if code != SAFE_STOP:
            return code, entered
        entered = True  # a singular configuration: safe mode begins here
    return _safe_stop(W, fol, q, dq, damping, D), entered


def _safe_stop(W: Any, fol: Any, q: Array, dq: Array, damping: float, D: Array) -> int:
    """The safe stop ``g - d dq`` into ``D[0]`` (waiting for the first sample, safe mode).

    Returns :data:`~armsync.control.sync.SAFE_STOP`, or ``NON_FINITE`` when no finite
    ``q`` was ever measured.
    """
    q_s, dq_s, ok = safe_state(W[0], q, dq)
    g = fol.gravity(q_s) if ok else np.full(len(q), np.nan)
    put(D[0], safe_stop_torque(g, dq_s, damping))
    return SAFE_STOP if ok and all_finite(D[0]) else NON_FINITE


# -- an estimator velocity source (make_source_command's sequence, Pinocchio in between) --
@register_jitable
def follower_reason(c, threshold):  # noqa: ANN001, ANN201
    """Why the follower's ``q`` is singular (an estimator source has no ``q_v``; 0: not)."""
    R_ref, rows, H, J6 = c[0], c[1], c[2], c[3]
    return singular_reason(coordinate_singularity(H, J6, R_ref, rows), math.inf, threshold)


@register_jitable
def source_terms(P, E, t, c_m, c, q, dq, dx_m, D):  # noqa: ANN001, ANN201
    """:func:`~armsync.control.sync.make_source_command`'s ``sample`` on the bundles."""
    R_ref_m, rows_m, H_m = c_m
    x_m = coordinates_of(H_m, R_ref_m, rows_m)
    _source_step(P, E, t, c, x_m, x_m, q, dq, dx_m, D)


@jit
def source_terms_step(P, E, t, c_m, c, q, dq, dx_m, D):  # noqa: ANN001, ANN201
    """An estimator source's bare sample (record elements ``P``, ``E``): ``E``, ``D`` written."""
    source_terms(P, E, t, c_m, c, q, dq, dx_m, D)


@jit
def source_begin(W, t, q_m, present, q, timeout):  # noqa: ANN001, ANN201
    """The watchdog takes the leader sample: ``(run_law, entered_safe_mode)``."""
    return watchdog(W[0], t, q_m, present, q, timeout)


@jit
def source_end(PF, E, W, t, threshold, c_m, c, q, dq, dx_m, D):  # noqa: ANN001, ANN201
    """The follower-only singular stop, then the estimator source's sample, on records.

    Returns :data:`~armsync.control.sync.SAFE_STOP` when the follower's ``q`` is singular
    (safe mode entered in ``W``, nothing else written), else ``LAW_RAN`` or ``NON_FINITE``.
    """
    if threshold > 0.0:  # 0 checks nothing
        reason = follower_reason(c, threshold)
        if reason != 0:
            enter_safe_mode(W[0], t, reason)
            return SAFE_STOP
    source_terms(PF[0], E[0], t, c_m, c, q, dq, dx_m, D)
    return LAW_RAN if all_finite(D[0]) else NON_FINITE


@jit
def _follower_reason(c, threshold):  # noqa: ANN001, ANN202
    return follower_reason(c, threshold)


def source_leader_bundle(lead: Any, q_m: Array) -> tuple[Array, ...]:
    """``c_m`` of an estimator source: the leader's placement at the held sample ``q_m``."""
    return (lead.reference_rotation, lead.coordinate_rows, np.asarray(lead.raw_placement(q_m)))


def source_command(P: Any, E: Any, W: Any, t: float, lead: Any, fol: Any, q_m: Array,
                   present: bool, q: Array, dq: Array, dx_m: Array, timeout: float,
                   damping: float, threshold: float, D: Array) -> tuple[int, bool]:
    """:func:`armsync.control.sync.make_source_command`'s ``command`` for URDF arms.

    ``P``, ``E`` (the estimator record), ``W`` are one-element record arrays. The
    watchdog, then the fewest Pinocchio calls (the leader's placement at the held sample,
    the follower's terms), then the follower-only singular stop, the estimator and the
    follower law in one compiled call; or the safe stop.
    """
    run, entered = source_begin(W, t, q_m, present, q, timeout)
    if run:
        args = (P, E, W, t, threshold, source_leader_bundle(lead, W[0]["last_qm"]),
                follower_bundle(fol, q, dq), q, dq, dx_m, D)
        code = _bound("source_end", source_end, lead, fol, args)(*args)
        if code != SAFE_STOP:
            return code, entered
        entered = True  # a singular configuration: safe mode begins here
    return _safe_stop(W, fol, q, dq, damping, D), entered


def source_sample(P: Any, E: Any, t: float, lead: Any, fol: Any, q_m: Array, q: Array,
                  dq: Array, dx_m: Array, D: Array) -> None:
    """An estimator source's bare sample (``law_step``): ``P``, ``E`` record elements."""
    args = (P, E, t, source_leader_bundle(lead, q_m), follower_bundle(fol, q, dq), q, dq,
            dx_m, D)
    _bound("source_terms_step", source_terms_step, lead, fol, args)(*args)


def source_singular_check(E: Any, t: float, lead: Any, fol: Any, q: Array,
                          threshold: float) -> int:
    """:func:`follower_reason` at ``q`` for a call without the laws (``E`` is not read)."""
    reason: Any = _follower_reason
    return int(reason(follower_bundle(fol, q, np.zeros(len(q))), threshold))


@jit
def _coordinate_terms(H, J6, dJ6, dq, R_ref, rows):  # noqa: ANN001, ANN202
    return coordinate_terms(H, J6, dJ6, dq, R_ref, rows)


@jit
def _coordinate_kinematics(H, J6, R_ref, rows):  # noqa: ANN001, ANN202
    return coordinate_kinematics(H, J6, R_ref, rows)


def kinematics(arm: Any, q: Array) -> tuple[Array, Array]:
    """``(x, J)`` of a URDF arm: two Pinocchio calls, the coordinates compiled."""
    H, J6 = arm.raw_placement_jacobian(q)
    return _coordinate_kinematics(np.asarray(H), np.asarray(J6), arm.reference_rotation,
                                  arm.coordinate_rows)


def dynamics(arm: Any, q: Array, dq: Array) -> tuple[Array, ...]:
    """``(x, J, dJ, M, C, F, g)`` of a URDF arm: Pinocchio in one pass, the rest compiled."""
    H, J6, dJ6, M, C, g = arm.raw_terms(q, dq)
    x, J, dJ = _coordinate_terms(np.asarray(H), np.asarray(J6), np.asarray(dJ6),
                                 np.ascontiguousarray(dq, dtype=float), arm.reference_rotation,
                                 arm.coordinate_rows)
    return x, J, dJ, M + np.diag(arm.armature_vector), C, arm.friction_matrix(q), g
