"""The embeddable synchronization controller: virtual manipulator + follower law.

:class:`SyncController` holds the virtual manipulator's state ``(q_v, z)`` and evaluates
Eq. (8), (10), (11), (19) and (21)-(28) of [1]_ once per sample:

.. code-block:: python

    ctrl = SyncController(armsync.load_scenario("paper"))
    tau = ctrl.step(t, q_m_measured, q, dq)    # joint torques for the follower

Between two calls the virtual state is advanced by forward Euler of (10)-(11) over the
actual time difference of the two calls (so sampling jitter is handled). Each call
returns a fresh torque array, always finite (or raises :class:`NonFiniteCommand`). The
inputs are checked once, here: ``t`` finite and never decreasing, every vector of the
arms' size; a bad one raises :class:`ControllerInputError` naming it. For two-link arms
and URDF arms in rows of the pose the step is one compiled (numba) call; the adaptive law
on URDF arms runs the numpy implementation of the same laws. A singular follower or
virtual-manipulator configuration (singularity measure below
``simulation.singular_threshold``) enters the safe mode before any law runs, on every
backend. A refused call (:class:`ControllerInputError`, :class:`NonFiniteCommand`)
changes no state. The sampled-data simulator runs the same compiled step inside its
compiled loop. The ``oracle-ff`` law needs the true leader
velocity, which a real controller does not have; :meth:`step` rejects it.

``follower_control.velocity_source`` other than the virtual manipulator: the estimator
sources ``finite-difference``, ``dirty-derivative`` and ``high-gain-observer``
(:mod:`armsync.control.estimators`) run the step the simulator's realistic loop runs
(:func:`armsync.control.sync.make_source_step`) behind the same safety layer
(:func:`~armsync.control.sync.make_source_command`; the singular stop checks the
follower only: there is no ``q_v``); ``oracle`` too, only through :meth:`command` or
:meth:`law_step` with the true leader velocity ``dx_m`` (:meth:`step` refuses it).
``rodriguez-nijmeijer`` is refused: its observer is driven by the leader's commanded
torque, which the follower's controller does not receive.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armsync.config.redundancy import virtual_start
from armsync.config.scenario import Scenario
from armsync.control.estimators import bandwidth_of, new_estimator
from armsync.control.params import follower_params, initial_virtual_state
from armsync.control.safety import REASONS, new_watchdog
from armsync.control.sync import (
    DIAGNOSTICS,
    NON_FINITE,
    make_command,
    make_follower_side,
    make_singularity_check,
    make_source_command,
)
from armsync.errors import InputError
from armsync.fast import pose
from armsync.fast.backend import Backend, resolve_backend
from armsync.fast.bound import bound_entry
from armsync.fast.family import compiled_arm, compiled_module
from armsync.loop.state import initial_state, split_sizes, state_sizes
from armsync.models.base import (
    Array,
    arm_dynamics,
    arm_kinematics,
    arm_singularity,
    coordinate_count,
)

#: The controller sample, command and singularity check of the numpy path, for any pair
#: of ArmModel objects.
_, numpy_controller_step, _ = make_follower_side(arm_kinematics, arm_dynamics)
numpy_command = make_command(arm_dynamics, numpy_controller_step, arm_singularity)
numpy_singular = make_singularity_check(arm_singularity)
#: The same for an estimator velocity source: its command, bare sample and follower check.
numpy_source_command, numpy_source_sample, numpy_source_check = make_source_command(
    arm_kinematics, arm_dynamics, arm_singularity)

__all__ = ["DIAGNOSTICS", "Backend", "ControllerInputError", "NonFiniteCommand",
           "SyncController", "resolve_backend"]


class NonFiniteCommand(RuntimeError):
    """The laws produced a non-finite torque; it is never sent (the message has the state)."""


class ControllerInputError(InputError):
    """An argument of :meth:`SyncController.command` is invalid; the message names it."""


_F8 = np.dtype(np.float64)


def _vector(name: str, value: Any, n: int, finite: bool = False) -> Array:
    """``value`` as a float array of shape ``(n,)``, NaN allowed unless ``finite``.

    NaN is a missing measurement. Complex, boolean or text entries are refused, not
    converted (a complex number's imaginary part is never dropped).
    """
    if (type(value) is np.ndarray and value.dtype == _F8 and value.shape == (n,)
            and value.flags.c_contiguous and not finite):
        return value  # already what the compiled call takes (the common case, kept cheap)
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "iufO":  # complex (its imaginary part), bool, text
            raise TypeError
        arr = np.ascontiguousarray(raw, dtype=float)  # one type for the compiled call
    except (TypeError, ValueError, OverflowError):
        raise ControllerInputError(f"{name}: expected {n} numbers (real), got {value!r}"
                                   ) from None
    if arr.shape != (n,):
        raise ControllerInputError(f"{name}: expected {n} numbers (shape ({n},)), got shape "
                                   f"{arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise ControllerInputError(f"{name}: expected {n} numbers (finite), got {arr.tolist()}")
    return arr


def _on_elements(fn: Any, records: int) -> Any:
    """``fn`` called with the elements of its first ``records`` one-element record arrays."""
    def call(*args: Any) -> Any:
        return fn(*(a[0] for a in args[:records]), *args[records:])
    return call


class SyncController:
    """Virtual manipulator and follower law with their state, for a real control loop.

    Parameters
    ----------
    scenario : Scenario
        Supplies the leader's kinematics, the follower's model and all gains.
    backend : {"auto", "numba", "fused", "numpy"}
        Implementation of the step (the same functions, compiled or not).

    Its state is three records: :attr:`params` (gains, read only), :attr:`state` (the
    virtual manipulator's ``q_v``, ``z`` and their rates) and :attr:`watch` (the safety
    layer's held sample and counters); with an estimator velocity source a fourth,
    :attr:`estimator` (:func:`armsync.control.estimators.new_estimator`), which the step
    advances instead of :attr:`state`. One :meth:`command` is one call of
    ``command`` of :func:`armsync.control.sync.make_follower_side` (an estimator source:
    of :func:`armsync.control.sync.make_source_command`), compiled (backend ``"numba"``).

    Raises
    ------
    ControllerInputError
        ``follower_control.velocity_source = "rodriguez-nijmeijer"``: its observer needs
        the leader's commanded torque, which the follower's controller does not have.
    """

    def __init__(self, scenario: Scenario, backend: Backend = "auto") -> None:
        source = scenario.follower_control.velocity_source
        if source == "rodriguez-nijmeijer":  # the simulator has the leader's torque, we don't
            raise ControllerInputError(
                "follower_control.velocity_source: 'rodriguez-nijmeijer' is a model-based "
                "observer driven by the leader's commanded torque, which a controller of the "
                "follower does not receive (only the leader's joint positions); it runs in "
                "armsync.simulate only. SyncController supports 'virtual-manipulator', "
                "'finite-difference', 'dirty-derivative', 'high-gain-observer' and 'oracle' "
                "(with the true dx_m)")
        #: the leader-velocity source (``follower_control.velocity_source``)
        self.source = source
        self._virtual, self._oracle = source == "virtual-manipulator", source == "oracle"
        self.scenario = scenario
        self.backend = resolve_backend(scenario, backend)
        #: joints of the leader and of the follower, operational coordinates (n != m: issue 15)
        self.n_m, self.m, self.n = (scenario.leader.n, coordinate_count(scenario.leader),
                                    scenario.follower.n)
        # the named record the laws read: sized, not size-free (compiled_records), as the
        # state records below: ur5-to-ur10's step took 43 us size-free against 26-38 us
        # sized (both on a loaded machine: the static shapes, and numba's own unboxing)
        self.params = follower_params(scenario)
        self._threshold = scenario.simulation.singular_threshold
        # the state records and the diagnostics are views of one buffer, so that a refused
        # call is undone by one copy (:meth:`_undo`)
        S = initial_virtual_state(self.params, np.zeros(self.n_m), np.zeros(self.m))
        W = new_watchdog(self.n_m, 0, self.n)
        records = [S, W]
        if not self._virtual:  # the estimator's record, at the scenario's first leader x_m
            q_m0 = split_sizes(initial_state(scenario), *state_sizes(scenario))[0]
            self._x_m0 = np.asarray(scenario.leader.fk(q_m0), dtype=float)
            self._omega = bandwidth_of(scenario.virtual.L2)
            records.append(new_estimator(source, self._omega, self._x_m0))
        sizes = [-(-a.nbytes // 8) * 8 for a in records]
        self._blob = np.zeros(sum(sizes) + len(DIAGNOSTICS) * self.n * 8, np.uint8)
        self._saved = self._blob.copy()
        self.state = self._blob[:S.nbytes].view(S.dtype)  # the record the step advances
        self.watch = self._blob[sizes[0]:sizes[0] + W.nbytes].view(W.dtype)
        self._last_t = self.watch["last_t"]  # a float view of the field: cheap to read
        #: an estimator source's record (``None`` for the virtual manipulator)
        self.estimator: np.ndarray | None = None
        if not self._virtual:
            E, at = records[2], sizes[0] + sizes[1]
            self.estimator = self._blob[at:at + E.nbytes].view(E.dtype)
        #: the record the step advances: the virtual manipulator's, or the estimator's
        self._record = self.state if self.estimator is None else self.estimator
        self._D = self._blob[sum(sizes):].view(np.float64).reshape(len(DIAGNOSTICS), self.n)
        self._tau = self._D[0]  # a view: written in place by every step (rows of m: the head)
        self._zero_m, self._zero_x = np.zeros(self.n_m), np.zeros(self.m)
        lead, fol = scenario.leader, scenario.controller_follower  # the model it believes
        self._c_m: Any = lead
        self._c: Any = fol
        self._singular_fn: Any = _on_elements(numpy_singular, 1)
        #: the compiled entry point of ``command`` for its argument types (backend numba)
        self._bound: Any = None
        if self.backend == "numba":  # two-link or URDF arms: their family's compiled loop
            fast = compiled_module(scenario)
            self._c_m, self._c = compiled_arm(lead, scenario), compiled_arm(fol, scenario)
            self._step_fn: Any = fast.controller_step
            self._command_fn: Any = fast.command
            self._singular_fn = fast.singular_reason
        elif self.backend == "fused":

            self._step_fn = _on_elements(pose.controller_step, 2)
            self._command_fn = pose.command
            self._singular_fn = pose.singular_check
        else:
            self._step_fn = _on_elements(numpy_controller_step, 2)
            self._command_fn = _on_elements(numpy_command, 3)
        if not self._virtual:  # the same entry forms on the estimator record
            self._source_entries()
        self.reset()

    def _source_entries(self) -> None:
        """The step, command and singular check of an estimator source, per backend."""
        if self.backend == "numba":
            fast = compiled_module(self.scenario)
            self._step_fn = fast.source_sample
            self._command_fn = fast.source_command
            self._singular_fn = fast.source_singular_reason
        elif self.backend == "fused":

            self._step_fn = _on_elements(pose.source_sample, 2)
            self._command_fn = pose.source_command
            self._singular_fn = pose.source_singular_check
        else:
            self._step_fn = _on_elements(numpy_source_sample, 2)
            self._command_fn = _on_elements(numpy_source_command, 3)
            self._singular_fn = _on_elements(numpy_source_check, 1)

    # -- state -----------------------------------------------------------------------
    def reset(self, q_v: Array | None = None, z: Array | None = None) -> None:
        """Restart from ``q_v`` (default: IK of the scenario's ``x_v(0)``) and ``z``.

        Also leaves safe mode and clears the counters and events. A ``q_v`` or ``z`` of
        the wrong size or not finite raises :class:`ControllerInputError` (nothing reset).
        An estimator source restarts its record at the scenario's first leader position
        (nothing held); it has no virtual manipulator, so a ``q_v`` or ``z`` is refused.
        """
        sc = self.scenario
        if not self._virtual and (q_v is not None or z is not None):
            name = "q_v" if q_v is not None else "z"
            raise ControllerInputError(f"{name}: the velocity source {self.source!r} has no "
                                       "virtual manipulator to restart")
        qv = (virtual_start(sc) if q_v is None
              else _vector("q_v", q_v, self.n_m, finite=True))
        zz = _vector("z", sc.initial.z if z is None else z, self.m, finite=True)
        self.state[...] = initial_virtual_state(self.params, qv, zz)
        safety = sc.safety
        # the samples that fit in the timeout at the controller's rate, and one more: the
        # clock's own rule always comes first when the clock runs
        self._max_missed = math.floor(safety.leader_timeout_s * sc.simulation.sample_rate_hz
                                      + 1e-9) + 1
        self.watch[...] = new_watchdog(self.n_m, self._max_missed, self.n)
        if self.estimator is not None:
            self.estimator[...] = new_estimator(self.source, self._omega, self._x_m0)
        self.events: list[dict[str, object]] = []

    @property
    def q_v(self) -> Array:
        """The virtual manipulator's joint positions (a copy).

        NaN (``n_m`` of them) for an estimator source, which has no virtual manipulator
        (as the simulator's ``q_v`` signal of such a run).
        """
        if not self._virtual:
            return np.full(self.n_m, np.nan)
        return np.array(self.state[0]["q_v"])

    @property
    def theta_hat(self) -> Array:
        """The adaptive law's parameter estimate (a copy; ``theta_0`` for the other laws)."""
        return np.array(self.state[0]["theta"])

    @property
    def z(self) -> Array:
        """The integral state ``z`` of Eq. (11) (a copy; zeros for an estimator source)."""
        if not self._virtual:
            return np.zeros(self.m)
        return np.array(self.state[0]["z"])

    @property
    def last(self) -> dict[str, Array]:
        """Diagnostics of the last step by :data:`DIAGNOSTICS` name (views).

        An estimator source's ``x_v``, ``dx_v`` are its reference ``x_ref``, ``v_ref``;
        ``e_v = x_ref - x_m``; ``z`` zeros (the simulator's signals of such a run).
        """
        return {name: self._D[i] if name == "tau" else self._D[i, :self.m]
                for i, name in enumerate(DIAGNOSTICS)}

    @property
    def steps(self) -> int:
        """Calls of :meth:`command` since the last reset."""
        return int(self.watch[0]["steps"])

    @property
    def leader_samples_missed(self) -> int:
        """Missing or non-finite leader samples since the last reset."""
        return int(self.watch[0]["missed"])

    @property
    def safe_mode_since(self) -> float | None:
        """When safe mode was entered (latched until :meth:`reset`), or ``None``."""
        t = float(self.watch[0]["safe_since"])
        return None if t != t else t

    # -- the step -------------------------------------------------------------------
    def command(self, t: float, q_m: Array | None, q: Array, dq: Array,
                dx_m: Array | None = None) -> Array:
        """:meth:`step` with the safety layer: missing leader samples, safe mode, checks.

        A missing (``None``) or non-finite leader sample is counted and replaced by the
        last valid one (the measurement is held). Until the first valid sample, and in
        safe mode, the torque is ``g(q) - stop_damping * dq`` (a damped stop against
        gravity; at the last finite ``q``, at rest, if the measured state is not
        finite). Safe mode begins, latched until :meth:`reset` and recorded in
        :attr:`events`, after ``safety.leader_timeout_s`` without a valid sample (from
        the first call if none came), after more consecutive missing samples than that
        time holds at the controller's rate (a stuck clock), when the controller was
        not called for that long, or, before the laws run, when the measured ``q`` or
        the virtual manipulator's ``q_v`` is singular (the arm's singularity measure
        below ``simulation.singular_threshold``). A non-finite torque raises
        :class:`NonFiniteCommand` and is never returned; the array returned is fresh
        (later calls do not change it). A refused call changes no state.

        With an estimator velocity source the laws are the estimator's and the follower
        law's on the held sample (the singular stop checks ``q`` only); ``dx_m`` (the true
        leader velocity) is required by the ``oracle`` source and read by it only.

        Raises
        ------
        ControllerInputError
            ``t`` not a finite real number or earlier than the last call's; a vector of
            the wrong size or not real numbers; no ``dx_m`` for the ``oracle`` source.
        NonFiniteCommand
            The torque is not finite (the laws', or no finite ``q`` was ever measured).
        """
        t = self._check_time(t)
        n = self.n
        qm = self._zero_m if q_m is None else _vector("q_m", q_m, self.n_m)
        q, dq = _vector("q", q, n), _vector("dq", dq, n)
        v = (self._zero_x if dx_m is None and not self._oracle  # the common case, first
             else self._leader_velocity(dx_m))
        safety = self.scenario.safety
        self._saved[:] = self._blob  # what a refused call goes back to
        args = (self.params, self._record, self.watch, t, self._c_m, self._c, qm,
                q_m is not None, q, dq, v, safety.leader_timeout_s, safety.stop_damping,
                self._threshold, self._D)
        if self._bound is None and self.backend == "numba":  # skip numba's dispatch
            self._bound = bound_entry(self._command_fn, *args)
        try:
            code, entered = (self._bound or self._command_fn)(*args)
        except (ValueError, OverflowError, ZeroDivisionError):
            # the numpy path's math functions refuse inf where compiled code gives NaN
            if np.all(np.isfinite(q)) and np.all(np.isfinite(dq)):
                self._undo()
                raise  # finite input: a real bug, not a measurement
            code, entered = NON_FINITE, False
            self._D[0] = np.nan
        if code == NON_FINITE:
            message = (f"step {self.steps} at t = {t:.6g} s: non-finite torque "
                       f"{self._tau.tolist()} for q = {q.tolist()}, dq = {dq.tolist()}, "
                       f"q_m = {self.watch[0]['last_qm'].tolist()}")
            self._undo()
            raise NonFiniteCommand(message)
        if entered:
            self.events.append({"t_s": t, "event": "safe-mode",
                                "reason": self._reason(int(self.watch[0]["reason"]))})
        return self._tau.copy()

    def _leader_velocity(self, dx_m: Array | None) -> Array:
        """``dx_m`` checked (zeros when ``None``; the ``oracle`` source requires it)."""
        if dx_m is None:
            if self._oracle:
                raise ControllerInputError(f"dx_m: the 'oracle' velocity source needs the true "
                                           f"leader velocity ({self.m} numbers), got None")
            return self._zero_x
        return _vector("dx_m", dx_m, self.m)

    def _undo(self) -> None:
        """Back to the state before this call (a refused call changes nothing)."""
        self._blob[:] = self._saved

    def _reason(self, code: int) -> str:
        """The text of :data:`~armsync.control.safety.REASONS` ``[code]`` for this scenario."""
        safety = self.scenario.safety
        return REASONS[code].format(timeout=safety.leader_timeout_s, calls=self._max_missed,
                                    threshold=self._threshold)

    def _check_time(self, t: Any) -> float:
        """``t`` as a finite float, not before the last call's."""
        if type(t) is not float:  # a Python float is the common case: no conversion
            if isinstance(t, bool) or not isinstance(t, int | np.floating | np.integer):
                raise ControllerInputError(f"t: expected a time in seconds, got {t!r}")
            try:
                t = float(t)
            except OverflowError:  # an int beyond the float range
                raise ControllerInputError(f"t: must be finite, got {t!r}") from None
        if not math.isfinite(t):
            raise ControllerInputError(f"t: must be finite, got {t!r}")
        last = float(self._last_t[0])
        if last == last and t < last:
            raise ControllerInputError(f"t: the clock went backwards, {t!r} s after {last!r} s")
        return t

    def step(self, t: float, q_m: Array, q: Array, dq: Array) -> Array:
        """Joint torques for the follower at time ``t`` from the measured positions.

        ``q_m``: leader joint positions (the only leader measurement); ``q``, ``dq``:
        follower joint positions and velocities.
        """
        if self.scenario.follower_control.law == "oracle-ff":
            raise InputError("follower_control.law: 'oracle-ff' needs the true leader velocity; "
                             "it exists for simulation diagnosis only")
        if self._oracle:
            raise InputError("follower_control.velocity_source: 'oracle' needs the true leader "
                             "velocity; pass it as command(..., dx_m=...) (simulation "
                             "diagnosis only)")
        return self.command(t, q_m, q, dq, None)

    def law_step(self, t: float, q_m: Array, q: Array, dq: Array,
                 dx_m: Array | None = None) -> Array:
        """The bare laws, without the safety layer: one sample of (10)-(11) and (21)-(28).

        ``dx_m`` (the true leader velocity) is read only by the ``oracle-ff`` law and the
        ``oracle`` source (which requires it), which exist for simulation diagnosis.
        An estimator source: one sample of its estimator and of the follower law on
        ``q_m``. Returns a copy of :attr:`last` ``["tau"]``, which
        may be non-finite (no safety layer here). The arguments are checked as in
        :meth:`command`; a singular ``q`` or ``q_v`` (as in :meth:`command`) raises
        :class:`NonFiniteCommand` before the laws run. A refused call changes no state.
        """
        t = self._check_time(t)
        n = self.n
        qm, q, dq = (_vector("q_m", q_m, self.n_m), _vector("q", q, n),
                     _vector("dq", dq, n))
        v = self._leader_velocity(dx_m)
        reason = int(self._singular_fn(self._record, t, self._c_m, self._c, q,
                                       self._threshold))
        if reason != 0:
            where = f", q_v = {self.q_v.tolist()}" if self._virtual else ""
            raise NonFiniteCommand(f"t = {t:.6g} s: {self._reason(reason)}: the laws did not "
                                   f"run, for q = {q.tolist()}{where}")
        self._saved[:] = self._blob
        try:
            self.watch[0]["last_t"] = t
            self._step_fn(self.params, self._record, t, self._c_m, self._c, qm, q, dq, v,
                          self._D)
        except BaseException:
            self._undo()
            raise
        return self._tau.copy()
