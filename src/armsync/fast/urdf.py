"""The closed loop of URDF arms (any n, m in rows of the pose), compiled end to end with numba.

Nothing here is a law or a model term: :func:`armsync.loop.compose.make_loop` composes
the laws of :mod:`armsync.control` with the term functions of
:mod:`armsync.models.urdf_terms` (the rigid-body algorithms of :mod:`armsync.models.chain`
on the arm's own Pinocchio data, equal to Pinocchio's calls to 1e-12), and this module
compiles the result, as :mod:`armsync.fast.planar2` does for two-link arms, with the same
entry points and arguments. The arms are :class:`~armsync.models.urdf_terms.UrdfArrays`
and the records size-free (:func:`armsync.fast.family.compiled_records`): every pair of
URDF arms, of any sizes, has the same compiled types, so one compile serves them all. Not
the adaptive law: its compiled regressor
(:func:`armsync.models.chain_regressor.slotine_li_regressor`, Pinocchio's to 1e-12) made
the cold compile ten times longer (below).
"""

from __future__ import annotations

import numba
from numba.extending import register_jitable

from armsync.control.sync import make_command, make_singularity_check, make_source_command
from armsync.loop.compose import make_loop
from armsync.loop.realistic import make_realistic
from armsync.loop.state import jacobian_det
from armsync.models import urdf_terms as U

jit = numba.njit(cache=True, nogil=True)


@register_jitable
def _signed(c, q):  # noqa: ANN001, ANN202
    """``(measure, det J)`` of the sample checks, one frame Jacobian for both."""
    measure, J = U.singularity_and_jacobian(c, q)
    return measure, jacobian_det(J)


# The adaptive law's regressor (:func:`armsync.models.urdf_terms.regressor`, Pinocchio's to 1e-12)
# is not composed in: inlined into every entry point it took the cold compile of the
# sampled loop from about 70 s to 810 s. URDF arms with law = "adaptive" run numpy.
_LOOP = make_loop(U.kinematics, U.terms, U.joint_terms, U.singularity, regressor=None,
                  plant_accel=U.accel, arrays=True, signed_singularity=_signed)
_rhs, _signals_at, _sampled = _LOOP.rhs, _LOOP.signals_at, _LOOP.sampled_loop
_recorded = _LOOP.recorded_loop
_step, _rk4 = _LOOP.controller_step, _LOOP.plant_rk4
#: the embeddable controller's sample: the loop's step, the singular-configuration stop
_command = make_command(U.terms, _step, U.singularity)
_singular = make_singularity_check(U.singularity)
#: the embeddable controller with an estimator source (make_source_command)
_source_command, _source_sample, _source_check = make_source_command(
    U.kinematics, U.terms, U.singularity)


@jit
def rhs(t, y, phase, PL, PF, c_m, c, c_pm, c_p):  # noqa: ANN001, ANN201
    """The continuous closed loop ``dy/dt`` (:func:`~armsync.loop.compose.make_loop`)."""
    return _rhs(t, y, phase, PL[0], PF[0], c_m, c, c_pm, c_p)


@jit
def signals_at(t, y, PL, PF, c_m, c, row):  # noqa: ANN001, ANN201
    """The signals of the continuous loop at one sample, into ``row``."""
    _signals_at(t, y, PL[0], PF[0], c_m, c, row)


@jit
def sampled_loop(PL, PF, S, c_m, c, c_pm, c_p, q_m, dq_m, q, dq, times, substeps, thr,  # noqa: ANN001, ANN201, E501
                 bound, out, theta_out):
    """The sampled-data loop with ideal sensors; returns ``(filled, code, arm)``."""
    return _sampled(PL[0], PF[0], S[0], c_m, c, c_pm, c_p, q_m, dq_m, q, dq, times, substeps,
                    thr, bound, out, theta_out)


@jit
def recorded_loop(PL, PF, S, c_m, c, c_p, rec, q, dq, times, substeps, thr, bound, out,  # noqa: ANN001, ANN201, E501
                  theta_out):
    """The sampled-data loop with a recorded leader; returns ``(filled, code, arm)``."""
    return _recorded(PL[0], PF[0], S[0], c_m, c, c_p, rec, q, dq, times, substeps, thr, bound,
                     out, theta_out)


@jit
def controller_step(PF, S, t, c_m, c, q_m, q, dq, dx_m, D):  # noqa: ANN001, ANN201
    """One sample of the embeddable controller: ``S`` and ``D`` are written."""
    _step(PF[0], S[0], t, c_m, c, q_m, q, dq, dx_m, D)


@jit
def command(PF, S, W, t, c_m, c, q_m, present, q, dq, dx_m, timeout, damping, threshold, D):  # noqa: ANN001, ANN201, E501
    """One sample behind the safety layer; returns ``(code, entered safe mode)``."""
    return _command(PF[0], S[0], W[0], t, c_m, c, q_m, present, q, dq, dx_m, timeout, damping,
                    threshold, D)


@jit
def singular_reason(S, t, c_m, c, q, threshold):  # noqa: ANN001, ANN201
    """Why ``q`` or ``q_v(t)`` is singular (:data:`armsync.control.safety.REASONS`), or 0."""
    return _singular(S[0], t, c_m, c, q, threshold)


@jit
def source_command(PF, E, W, t, c_m, c, q_m, present, q, dq, dx_m, timeout, damping,  # noqa: ANN001, ANN201, E501
                   threshold, D):
    """An estimator source's sample behind the safety layer: ``(code, entered safe mode)``."""
    return _source_command(PF[0], E[0], W[0], t, c_m, c, q_m, present, q, dq, dx_m, timeout,
                           damping, threshold, D)


@jit
def source_sample(PF, E, t, c_m, c, q_m, q, dq, dx_m, D):  # noqa: ANN001, ANN201
    """An estimator source's bare sample (no safety layer): ``E`` and ``D`` are written."""
    _source_sample(PF[0], E[0], t, c_m, c, q_m, q, dq, dx_m, D)


@jit
def source_singular_reason(E, t, c_m, c, q, threshold):  # noqa: ANN001, ANN201
    """Why the follower's ``q`` is singular (an estimator source has no ``q_v``), or 0."""
    return _source_check(E[0], t, c_m, c, q, threshold)


@jit
def plant_rk4(c, q, dq, tau, h, substeps):  # noqa: ANN001, ANN201
    """One arm's plant, Eq. (1), advanced by RK4 over ``h`` with ``tau`` held."""
    return _rk4(c, q, dq, tau, h, substeps)


_REAL = make_realistic(_LOOP, U.kinematics, U.terms, U.singularity)
_tick, _sample_both, _ode_loop = _REAL.tick, _REAL.sample_both, _REAL.ode_loop
_engine_period = _REAL.engine_period


@jit
def realistic_ode_loop(times, rng, R, F, c_m, c, c_pm, c_p, q_m, dq_m, q, dq, rows, cond):  # noqa: ANN001, ANN201, E501
    """The realistic run with ODE plants, compiled end to end (``R``: realistic_loop.Records)."""
    return _ode_loop(times, rng, R, F, c_m, c, c_pm, c_p, q_m, dq_m, q, dq, rows, cond)


@jit
def realistic_tick(k, times, rng, R, F, c_m, c, q_m, dq_m, q, dq, D, row, cond):  # noqa: ANN001, ANN201
    """One controller period of the realistic loop (the plants stepped by the caller)."""
    return _tick(k, times, rng, R, F, c_m, c, q_m, dq_m, q, dq, D, row, cond)


@jit
def realistic_sample(rng, R, t, q_m, dq_m, q, dq):  # noqa: ANN001, ANN201
    """Both arms' encoders sample the true state at ``t``."""
    _sample_both(rng, R, t, q_m, dq_m, q, dq)


@jit
def realistic_engine_period(k, times, rng, R, F, c_m, c, V, D, rows, cond):  # noqa: ANN001, ANN201
    """A physics-engine period of the realistic loop: sample, tick, controls written."""
    return _engine_period(k, times, rng, R, F, c_m, c, V, D, rows, cond)
