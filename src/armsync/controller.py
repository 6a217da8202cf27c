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

from typing import Any, Literal

import numpy as np

from armsync.config import Scenario
from armsync.control.params import follower_params, initial_virtual_state
from armsync.control.sync import DIAGNOSTICS, make_follower_side
from armsync.errors import InputError
from armsync.models.base import Array, arm_dynamics, arm_kinematics
from armsync.numeric import all_finite

Backend = Literal["auto", "numba", "fused", "numpy"]

#: The controller sample of the numpy path, for any pair of ArmModel objects.
_, numpy_controller_step = make_follower_side(arm_kinematics, arm_dynamics)

__all__ = ["DIAGNOSTICS", "NonFiniteCommand", "SyncController", "resolve_backend"]


class NonFiniteCommand(RuntimeError):
    """The laws produced a non-finite torque; it is never sent (the message has the state)."""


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
    """The implementation a scenario gets (the only place a backend is chosen).

    ``"auto"``: ``"numba"`` (everything compiled) for two-link scenarios, ``"fused"``
    (fewest Pinocchio calls + one compiled call for the laws) for 6-DOF ``pose-zyx``
    URDF pairs, ``"numpy"`` otherwise or without numba. Every backend runs the same
    functions of :mod:`armsync.control`, compiled or not.
    """
    from armsync.models.planar2 import Planar2

    two_link = isinstance(sc.leader, Planar2) and isinstance(sc.follower, Planar2)
    if backend == "numba" and not two_link:
        raise InputError("simulation.backend: 'numba' covers two-link (Planar2) arms only")
    if backend == "fused" and not _pose_pair(sc):
        raise InputError("simulation.backend: 'fused' covers 6-DOF pose-zyx URDF arms only")
    if backend == "numpy" or not numba_available():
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
    backend : {"auto", "numba", "fused", "numpy"}
        Implementation of the step (the same functions, compiled or not).
    """

    def __init__(self, scenario: Scenario, backend: Backend = "auto") -> None:
        self.scenario = scenario
        self.backend = resolve_backend(scenario, backend)
        n = scenario.leader.n
        self.n = n
        self.params = follower_params(scenario)  # the named record the laws read
        self._D = np.zeros((len(DIAGNOSTICS), n))
        self._tau = self._D[0]  # a view: written in place by every step
        self._zero = np.zeros(n)
        lead, fol = scenario.leader, scenario.follower
        if self.backend == "numba":
            from armsync.fast import planar2

            self._compiled: Any = planar2.controller_step
            self._c_m, self._c = lead.coeffs, fol.coeffs  # type: ignore[attr-defined]
        elif self.backend == "fused":
            from armsync.fast import pose

            self._compiled = pose.controller_step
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
        self.state = initial_virtual_state(self.n, qv, zz)  # the record the step advances

    @property
    def q_v(self) -> Array:
        """The virtual manipulator's joint positions (a copy)."""
        return np.array(self.state[0]["q_v"])

    @property
    def z(self) -> Array:
        """The integral state ``z`` of Eq. (11) (a copy)."""
        return np.array(self.state[0]["z"])

    @property
    def last(self) -> dict[str, Array]:
        """Diagnostics of the last step by :data:`DIAGNOSTICS` name (views)."""
        return {name: self._D[i] for i, name in enumerate(DIAGNOSTICS)}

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

    def law_step(self, t: float, q_m: Array, q: Array, dq: Array,
                 dx_m: Array | None = None) -> Array:
        """The bare laws, without the safety layer: one sample of (10)-(11) and (21)-(28).

        ``dx_m`` (the true leader velocity) is read only by the ``oracle-ff`` law, which
        exists for simulation diagnosis. Returns the torque view :attr:`last` ``["tau"]``.
        """
        return self._step(t, q_m, q, dq, dx_m)

    def _step(self, t: float, q_m: Array, q: Array, dq: Array, dx_m: Array | None) -> Array:
        v = self._zero if dx_m is None else dx_m
        if self.backend == "numba":
            self._compiled(self.params, self.state, t, self._c_m, self._c, q_m, q, dq, v,
                           self._D)
        elif self.backend == "fused":
            sc = self.scenario
            self._compiled(self.params[0], self.state[0], t, sc.leader, sc.follower,
                           q_m, q, dq, v, self._D)
        else:
            sc = self.scenario
            numpy_controller_step(self.params[0], self.state[0], t, sc.leader, sc.follower,
                                  np.asarray(q_m, dtype=float), np.asarray(q, dtype=float),
                                  np.asarray(dq, dtype=float), v, self._D)
        return self._tau
