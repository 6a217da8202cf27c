"""The embeddable synchronization controller: virtual manipulator + follower law.

:class:`SyncController` holds the virtual manipulator's state ``(q_v, z)`` and evaluates
Eq. (8), (10), (11), (19) and (21)-(28) of [1]_ once per sample:

.. code-block:: python

    ctrl = SyncController(armsync.load_scenario("paper"))
    tau = ctrl.step(t, q_m_measured, q, dq)    # joint torques for the follower

Between two calls the virtual state is advanced by forward Euler of (10)-(11) over the
actual time difference of the two calls (so sampling jitter is handled). The torque
array returned is owned by the controller and overwritten by the next call; copy it to
keep it. For two-link arms the step is one compiled (numba) call on preallocated
arrays, with no allocation; other arms use the numpy implementation of the same laws.
The sampled-data simulator drives this same object (or, for two-link arms, the same
compiled step inside its compiled loop). The ``oracle-ff`` law needs the true leader
velocity, which a real controller does not have; :meth:`step` rejects it.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from armsync.config import Scenario
from armsync.control.follower import follower_torque
from armsync.control.virtual import virtual_manipulator
from armsync.errors import InputError
from armsync.models.base import Array
from armsync.numeric import all_finite

Backend = Literal["auto", "numba", "fused", "numpy"]


class NonFiniteCommand(RuntimeError):
    """The laws produced a non-finite torque; it is never sent (the message has the state)."""

#: Names of the diagnostics of the last step, in the order of :attr:`SyncController.last`.
DIAGNOSTICS = ("tau", "x_m", "x_v", "dx_v", "e_v", "z", "x", "dx", "e", "s")


def clamp_to_reach(model: object, x: Array, dx: Array, margin: float) -> tuple[Array, Array]:
    """A two-link follower's target clamped to its annulus of reach, shrunk by ``margin``.

    Outside, ``x`` is projected radially onto the boundary and the component of ``dx``
    pointing further out is removed, so the target and the command stay bounded. Other
    arms are returned unchanged.
    """
    from armsync.models.planar2 import Planar2

    if not isinstance(model, Planar2):
        return x, dx
    r = float(np.hypot(x[0], x[1]))
    r_hi = model.a1 + model.a2 - margin
    r_lo = abs(model.a1 - model.a2) + margin
    if r_lo <= r <= r_hi or r == 0.0:
        return x, dx
    u = x / r
    bound = r_hi if r > r_hi else r_lo
    radial = float(u @ dx)
    outward = radial > 0 if r > r_hi else radial < 0
    return u * bound, (dx - radial * u) if outward else dx


def numba_available() -> bool:
    """Whether numba imports (the compiled backend is optional)."""
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    return True


def _pose_pair(sc: Scenario) -> bool:
    arms = (sc.leader, sc.follower)
    return all(type(a).__name__ == "PinocchioArm" and getattr(a, "coordinates", "") == "pose-zyx"
               for a in arms)


def resolve_backend(sc: Scenario, backend: Backend) -> Literal["numba", "fused", "numpy"]:
    """The implementation a scenario gets.

    ``"auto"``: ``"numba"`` (everything compiled) for two-link scenarios, ``"fused"``
    (fewest Pinocchio calls + one compiled call for the laws) for 6-DOF ``pose-zyx``
    URDF pairs, ``"numpy"`` otherwise or without numba.
    """
    from armsync.models.planar2 import Planar2

    two_link = isinstance(sc.leader, Planar2) and isinstance(sc.follower, Planar2)
    if backend == "numba" and not two_link:
        raise InputError("simulation.backend: 'numba' covers two-link (Planar2) arms only")
    if backend == "fused" and not _pose_pair(sc):
        raise InputError("simulation.backend: 'fused' covers 6-DOF pose-zyx URDF arms only")
    safety = sc.safety
    if backend == "numpy" or not numba_available() or safety.dls_threshold > 0 \
            or safety.workspace_margin > 0:  # the safety options are in the numpy laws
        return "numpy"
    if two_link:
        return "numba"
    return "fused" if _pose_pair(sc) else "numpy"


class SyncController:
    """Virtual manipulator and follower law with their state, for a real control loop.

    Parameters
    ----------
    scenario : Scenario
        Supplies the leader's kinematics, the follower's model and all gains.
    backend : {"auto", "numba", "numpy"}
        Implementation of the step (same equations).
    """

    def __init__(self, scenario: Scenario, backend: Backend = "auto") -> None:
        self.scenario = scenario
        self.backend = resolve_backend(scenario, backend)
        n = scenario.leader.n
        self.n = n
        self._diag = np.zeros(2 * n * len(DIAGNOSTICS))
        self._tau = self._diag[:n]  # a view: written in place by every step
        if self.backend == "numba":
            from armsync.fast import planar2_kernels as K
            from armsync.fast.pack import pack_follower

            self._K = K
            self._PF = pack_follower(scenario)
            self._S = np.zeros(K.S_SIZE)
        elif self.backend == "fused":
            from armsync.fast import pose_kernels

            self._P = pose_kernels
            fc, lead, fol = scenario.follower_control, scenario.leader, scenario.follower
            G = np.zeros((8, 6, 6))
            G[0], G[1] = scenario.virtual.L1, scenario.virtual.L2
            G[2], G[3], G[4] = fc.K_p, fc.K_d, fc.Lambda
            G[5] = fol.friction_matrix(np.zeros(6))
            G[6] = np.diag(fol.armature_vector)  # type: ignore[attr-defined]
            G[7, :3, :3] = lead.reference_rotation  # type: ignore[attr-defined]
            G[7, 3:, 3:] = fol.reference_rotation  # type: ignore[attr-defined]
            self._G = G
            self._flags = np.array([1.0 if fc.friction_model == "model" else 0.0,
                                    {"paper": 0.0, "virtual-ff": 1.0, "oracle-ff": 2.0}[fc.law]])
            self._out = np.zeros((10, 6))
            self._zero6 = np.zeros(6)
            self._S6 = np.zeros(pose_kernels.S6_SIZE)
        self.reset()

    # -- safety ------------------------------------------------------------------------
    def _reset_safety(self) -> None:
        self.steps = 0
        self.leader_samples_missed = 0
        self.safe_mode_since: float | None = None
        self.events: list[dict[str, object]] = []
        self._last_qm: Array | None = None
        self._last_valid_t: float | None = None

    def command(self, t: float, q_m: Array | None, q: Array, dq: Array,
                dx_m: Array | None = None) -> Array:
        """:meth:`step` with the safety layer: missing leader samples, safe mode, checks.

        A missing (``None``) or non-finite leader sample is counted and replaced by the
        last valid one (the measurement is held). After ``safety.leader_timeout_s``
        without a valid sample the follower enters safe mode, latched until
        :meth:`reset`: ``tau = g(q) - stop_damping * dq`` (a damped stop against
        gravity), recorded in :attr:`events`. A non-finite torque raises
        :class:`NonFiniteCommand` and is never returned.
        """
        self.steps += 1
        if q_m is not None and all_finite(q_m):
            self._last_qm = np.array(q_m, dtype=float)
            self._last_valid_t = t
        else:
            self.leader_samples_missed += 1
        safety = self.scenario.safety
        if self.safe_mode_since is None and (self._last_valid_t is None
                                             or t - self._last_valid_t > safety.leader_timeout_s):
            self.safe_mode_since = t
            self.events.append({"t_s": t, "event": "safe-mode",
                                "reason": f"no valid leader sample for more than "
                                          f"{safety.leader_timeout_s:g} s"})
        if self.safe_mode_since is not None or self._last_qm is None:
            fol = self.scenario.follower
            self._tau[:] = fol.gravity(q) - safety.stop_damping * np.asarray(dq)
            return self._tau
        tau = self._step(t, self._last_qm, q, dq, dx_m)
        if not all_finite(tau):
            raise NonFiniteCommand(f"step {self.steps} at t = {t:.6g} s: non-finite torque "
                                   f"{tau.tolist()} for q = {np.asarray(q).tolist()}, "
                                   f"dq = {np.asarray(dq).tolist()}, "
                                   f"q_m = {self._last_qm.tolist()}")
        return tau

    # -- state -----------------------------------------------------------------------
    def reset(self, q_v: Array | None = None, z: Array | None = None) -> None:
        """Restart from ``q_v`` (default: IK of the scenario's ``x_v(0)``) and ``z``.

        Also leaves safe mode and clears the counters and events.
        """
        self._reset_safety()
        sc = self.scenario
        qv = (sc.leader.inverse_kinematics(np.asarray(sc.initial.x_v)) if q_v is None
              else np.asarray(q_v, dtype=float))
        zz = np.asarray(sc.initial.z if z is None else z, dtype=float)
        if self.backend == "numba":
            S, K = self._S, self._K
            S[:] = 0.0
            S[K.S_QV:K.S_QV + 2] = qv
            S[K.S_Z:K.S_Z + 2] = zz
        elif self.backend == "fused":
            self._S6[:] = 0.0
            self._S6[0:6], self._S6[6:12] = qv, zz
        else:
            self._q_v: Array = qv.copy()
            self._z: Array = zz.copy()
            self._dq_v: Array = np.zeros(self.n)
            self._dz: Array = np.zeros(self.n)
            self._t_last: float | None = None

    @property
    def q_v(self) -> Array:
        """The virtual manipulator's joint positions (a copy)."""
        if self.backend == "numba":
            return self._S[self._K.S_QV:self._K.S_QV + 2].copy()
        if self.backend == "fused":
            return self._S6[0:6].copy()
        return self._q_v.copy()

    @property
    def z(self) -> Array:
        """The integral state ``z`` of Eq. (11) (a copy)."""
        if self.backend == "numba":
            return self._S[self._K.S_Z:self._K.S_Z + 2].copy()
        if self.backend == "fused":
            return self._S6[6:12].copy()
        return self._z.copy()

    @property
    def last(self) -> dict[str, Array]:
        """Diagnostics of the last step by :data:`DIAGNOSTICS` name (views)."""
        n = self.n
        return {name: self._diag[i * n:(i + 1) * n] for i, name in enumerate(DIAGNOSTICS)}

    # -- the step -------------------------------------------------------------------
    def step(self, t: float, q_m: Array, q: Array, dq: Array) -> Array:
        """Joint torques for the follower at time ``t`` from the measured positions.

        ``q_m``: leader joint positions (the only leader measurement); ``q``, ``dq``:
        follower joint positions and velocities.
        """
        if self.scenario.follower_control.law == "oracle-ff":
            raise InputError("follower_control.law: 'oracle-ff' needs the true leader velocity; "
                             "it exists for simulation diagnosis only")
        return self.command(t, q_m, q, dq, None)

    def _step_fused(self, t: float, q_m: Array, q: Array, dq: Array, dx_m: Array | None
                    ) -> Array:
        S = self._S6
        if S[25] > 0.5:  # forward Euler of (10)-(11) since the last call
            S[0:12] += (t - S[24]) * S[12:24]
        lead, fol = self.scenario.leader, self.scenario.follower
        H_m = lead.raw_placement(q_m)  # type: ignore[attr-defined]
        H_v, J6_v = lead.raw_placement_jacobian(S[0:6])  # type: ignore[attr-defined]
        H, J6, dJ6, M, C, g = fol.raw_terms(q, dq)  # type: ignore[attr-defined]
        self._P.controller_step6(H_m, H_v, J6_v, H, J6, dJ6, M, C, g, S, t, dq, self._G,
                                 self._flags, self._zero6 if dx_m is None else dx_m,
                                 self._out, self._diag)
        return self._tau

    def _step(self, t: float, q_m: Array, q: Array, dq: Array, dx_m: Array | None) -> Array:
        """:meth:`step`, with the true ``dx_m`` for the simulator's ``oracle-ff`` runs."""
        if self.backend == "numba":
            d0, d1 = (0.0, 0.0) if dx_m is None else (float(dx_m[0]), float(dx_m[1]))
            self._K.controller_step(self._PF, self._S, t, q_m[0], q_m[1], q[0], q[1], dq[0],
                                    dq[1], d0, d1, self._diag)
            return self._tau
        if self.backend == "fused":
            return self._step_fused(t, q_m, q, dq, dx_m)
        sc = self.scenario
        if self._t_last is not None:  # forward Euler of (10)-(11) since the last call
            h = t - self._t_last
            self._q_v = self._q_v + h * self._dq_v
            self._z = self._z + h * self._dz
        x_m = sc.leader.fk(q_m)
        thr = sc.safety.dls_threshold
        vm = virtual_manipulator(sc.leader, sc.virtual, self._q_v, self._z, x_m, thr)
        law = sc.follower_control.law
        v_ff = None if law == "paper" else vm.dx_v if law == "virtual-ff" else dx_m
        x_t, dx_t = vm.x_v, vm.dx_v
        if sc.safety.workspace_margin > 0:
            x_t, dx_t = clamp_to_reach(sc.follower, x_t, dx_t, sc.safety.workspace_margin)
        fo = follower_torque(sc.follower, sc.follower_control, sc.virtual, q, dq, x_t, dx_t,
                             vm.e_v, self._z, v_ff, thr)
        self._dq_v, self._dz, self._t_last = vm.dq_v, vm.dz, t
        for i, value in enumerate((fo.tau, x_m, vm.x_v, vm.dx_v, vm.e_v, self._z, fo.x, fo.dx,
                                   fo.e, fo.s)):
            self._diag[i * self.n:(i + 1) * self.n] = value
        return self._tau
