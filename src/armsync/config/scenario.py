"""Validated, frozen configuration of a synchronization scenario.

Every field is checked when the object is built, so an invalid scenario is rejected
before a run starts, with a message naming the field (``follower_control.K_p``, ...).
Gain matrices are stored as read-only ``n x n`` arrays.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from armsync.config.control import AdaptationSettings, controller_model, sub_table
from armsync.config.hardware import ActuatorSettings, PlantSettings, SafetySettings, SensorSettings
from armsync.config.leader import (
    RecordedLeader,
    check_plausible,
    check_recorded,
    positive,
    vector,
)
from armsync.config.link import LinkSettings, check_link
from armsync.config.mapping import (
    ResolvedMap,
    WorkspaceMap,
    check_mapped_recording,
    resolve_map,
)
from armsync.config.redundancy import NullspaceSettings, check_dimensions
from armsync.models.base import ArmModel, Array, coordinate_count
from armsync.models.path import TrapezoidalPath
from armsync.models.planar2 import Planar2

#: Points along the desired path checked for reachability before a run.
PATH_CHECK_POINTS = 101
#: Most samples a run may have (the time series are held in memory).
MAX_SAMPLES = 1e8
#: Relative tolerance for ``t_end * rate`` to count as a whole number of samples.
SAMPLE_GRID_TOL = 1e-9
#: Tolerance on the asymmetry of a gain matrix, relative to its largest entry.
SYMMETRY_RTOL = 1e-12

Mode = Literal["continuous", "sampled"]
#: Leader-velocity sources for the follower (armsync.control.estimators).
SOURCES = ("virtual-manipulator", "oracle", "finite-difference", "dirty-derivative",
           "high-gain-observer", "rodriguez-nijmeijer")
Backend = Literal["auto", "numba", "fused", "numpy"]
FrictionModel = Literal["model", "zero"]
FollowerLaw = Literal["paper", "virtual-ff", "oracle-ff", "adaptive"]
#: The follower laws: the paper's Eq. 28, two named feed-forward options (issue 3) and
#: the adaptive law of :mod:`armsync.control.adaptive` (issue 16).
FOLLOWER_LAWS: tuple[FollowerLaw, ...] = ("paper", "virtual-ff", "oracle-ff", "adaptive")


def gain_matrix(value: object, n: int, name: str) -> Array:
    """Build a symmetric positive-definite ``n x n`` gain matrix from a scenario value.

    A number ``k`` means ``k I``, a list of ``n`` numbers a diagonal matrix, and a
    list of ``n`` rows a full matrix.

    Raises
    ------
    ValueError
        Naming ``name`` when the value has the wrong shape or is not finite,
        symmetric and positive definite.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, a list or a matrix, got {value!r}") from None
    if arr.ndim == 0:
        mat = float(arr) * np.eye(n)
    elif arr.ndim == 1 and arr.shape == (n,):
        mat = np.diag(arr)
    elif arr.shape == (n, n):
        mat = arr.copy()
    else:
        raise ValueError(f"{name}: expected a number, {n} numbers or a {n}x{n} matrix, "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(mat)):
        raise ValueError(f"{name}: must be finite")
    scale = max(float(np.max(np.abs(mat))), 1.0)
    if np.max(np.abs(mat - mat.T)) > SYMMETRY_RTOL * scale:
        raise ValueError(f"{name}: must be symmetric")
    eig_min = float(np.min(np.linalg.eigvalsh(mat)))
    if eig_min <= 0.0:
        raise ValueError(f"{name}: must be positive definite (smallest eigenvalue {eig_min:g})")
    mat.setflags(write=False)
    return mat


@dataclass(frozen=True, eq=False)
class LeaderGains:
    """Operational-space PD gains of the leader's inverse-dynamics tracker."""

    K_p: Array
    K_d: Array
    n: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "K_p", gain_matrix(self.K_p, self.n, "leader_control.K_p"))
        object.__setattr__(self, "K_d", gain_matrix(self.K_d, self.n, "leader_control.K_d"))


@dataclass(frozen=True, eq=False)
class VirtualGains:
    """Gains ``L1``, ``L2`` of the virtual manipulator, Eq. (10) of [1]_."""

    L1: Array
    L2: Array
    pinv_damping: float = 0.01  # lambda [m] of the damped pseudo-inverse (n_m > m)
    nullspace_gain: float = 5.0  # k_0 [1/s]: q_v towards q_m in the null space (n_m > m)
    n: int = 2

    def __post_init__(self) -> None:
        positive(self.pinv_damping, "virtual.pinv_damping")
        positive(self.nullspace_gain, "virtual.nullspace_gain")
        object.__setattr__(self, "L1", gain_matrix(self.L1, self.n, "virtual.L1"))
        object.__setattr__(self, "L2", gain_matrix(self.L2, self.n, "virtual.L2"))
        if float(np.min(np.linalg.eigvalsh(self.L2))) <= 0.25:
            warnings.warn(
                "virtual.L2: smallest eigenvalue <= 1/4, so the Lyapunov function V_v of "
                "Eq. (13) is not positive definite and Theorem 1 does not apply",
                stacklevel=3,
            )


@dataclass(frozen=True, eq=False)
class FollowerGains:
    """Gains of the follower's sliding-surface law, Eq. (22)-(28) of [1]_.

    ``friction_model="model"`` uses the follower's friction ``F(x)`` in Eq. (28);
    ``"zero"`` assumes ``F(x) = 0`` there (the paper's approximate-model experiment).

    ``law`` selects the follower law: ``"paper"`` is Eq. (28) exactly; ``"virtual-ff"``
    adds ``M(x) L1 dx_v``, the virtual manipulator's own estimate of the unknown
    ``L1 J_m(q_m) dq_m`` of Eq. (25); ``"oracle-ff"`` adds the true ``M(x) L1 dx_m``
    (diagnosis only: it uses the leader velocity the scheme is not given);
    ``"adaptive"`` estimates the follower's dynamic parameters (``adaptation``).

    ``model`` holds the follower model the controller believes, as overrides of the
    ``[follower]`` table (``[follower_control.model]``); empty: the model is exact.
    """

    K_p: Array
    K_d: Array
    Lambda: Array
    friction_model: FrictionModel = "model"
    law: FollowerLaw = "paper"
    velocity_source: str = "virtual-manipulator"
    model: dict[str, Any] = field(default_factory=dict)
    adaptation: Any = field(default_factory=AdaptationSettings)
    nullspace: Any = field(default_factory=NullspaceSettings)  # config_redundancy
    n: int = 2

    def __post_init__(self) -> None:
        if not isinstance(self.model, dict):
            raise ValueError("follower_control.model: expected a table of [follower] keys")
        for name, cls in (("adaptation", AdaptationSettings), ("nullspace", NullspaceSettings)):
            object.__setattr__(self, name, sub_table(cls, getattr(self, name),
                                                     f"follower_control.{name}"))
        for name in ("K_p", "K_d", "Lambda"):
            object.__setattr__(self, name, gain_matrix(getattr(self, name), self.n,
                                                       f"follower_control.{name}"))
        if self.velocity_source not in SOURCES:
            raise ValueError(f"follower_control.velocity_source: expected one of "
                             f"{', '.join(SOURCES)}, got {self.velocity_source!r}")
        if self.velocity_source != "virtual-manipulator" and self.law != "paper":
            raise ValueError("follower_control.law: the feed-forward options belong to the "
                             "virtual manipulator; other velocity sources use the paper law")
        if self.law not in FOLLOWER_LAWS:
            raise ValueError(f"follower_control.law: expected one of {', '.join(FOLLOWER_LAWS)}, "
                             f"got {self.law!r}")
        if self.friction_model not in ("model", "zero"):
            raise ValueError("follower_control.friction_model: expected 'model' or 'zero', "
                             f"got {self.friction_model!r}")


@dataclass(frozen=True)
class InitialState:
    """Initial operational positions of the three arms (all at rest) and ``z(0)``."""

    x_m: tuple[float, ...]
    x_v: tuple[float, ...]
    x: tuple[float, ...]
    z: tuple[float, ...] | None = None
    n: int = 2

    def __post_init__(self) -> None:
        if self.z is None:
            object.__setattr__(self, "z", (0.0,) * self.n)
        for name in ("x_m", "x_v", "x", "z"):
            object.__setattr__(self, name, vector(getattr(self, name), self.n,
                                                  f"initial.{name}"))


@dataclass(frozen=True)
class SimSettings:
    """How the closed loop is integrated and sampled.

    Parameters
    ----------
    mode : {"continuous", "sampled"}
        ``"continuous"``: the whole loop as one ODE, adaptive integrator, restarted
        at the path breakpoints. ``"sampled"``: controllers evaluated at the sample
        instants with zero-order hold on torques, the virtual manipulator advanced by
        forward Euler, the arms integrated by RK4 between samples.
    t_end : float
        Simulated time [s].
    sample_rate_hz : float
        Controller rate in sampled mode, and the output sampling rate in both modes.
    method, rtol, atol
        ``scipy.integrate.solve_ivp`` method and tolerances (continuous mode).
    plant_substeps : int
        RK4 steps per sample for the arms (sampled mode).
    singular_threshold : float
        A run stops as ``"singular"`` when an arm's singularity measure
        (``|sin q2|`` for the two-link arm) falls below this.
    divergence_bound : float
        A run stops as ``"diverged"`` when any state component exceeds this in
        magnitude (or becomes non-finite).
    backend : {"auto", "numba", "fused", "numpy"}
        Implementation of the hot path: ``"auto"`` compiles the whole loop with numba
        (``"numba"``) for two-link arms and for URDF arms in rows of the pose (any ``n >=
        m``; their rigid-body terms by :mod:`armsync.models.chain` from the Pinocchio
        model; not the adaptive law), and uses numpy otherwise. ``"fused"`` (URDF arms in pose
        rows, not the adaptive law: the fewest Pinocchio calls plus one compiled call for
        the laws) is the compiled path's Pinocchio-checked twin. All compute the same
        equations.
    """

    mode: Mode = "continuous"
    t_end: float = 30.0
    sample_rate_hz: float = 1000.0
    method: str = "Radau"
    rtol: float = 1e-10
    atol: float = 1e-12
    plant_substeps: int = 2
    singular_threshold: float = 1e-3
    divergence_bound: float = 1e6
    backend: Backend = "auto"

    def __post_init__(self) -> None:
        if self.backend not in ("auto", "numba", "fused", "numpy"):
            raise ValueError(f"simulation.backend: expected 'auto', 'numba', 'fused' or "
                             f"'numpy', got {self.backend!r}")
        if self.mode not in ("continuous", "sampled"):
            raise ValueError(f"simulation.mode: expected 'continuous' or 'sampled', "
                             f"got {self.mode!r}")
        for name in ("t_end", "sample_rate_hz", "rtol", "atol", "singular_threshold",
                     "divergence_bound"):
            positive(getattr(self, name), f"simulation.{name}")
        if self.method not in ("Radau", "LSODA", "BDF", "RK45", "DOP853", "RK23"):
            raise ValueError(f"simulation.method: unknown solve_ivp method {self.method!r}")
        steps = self.t_end * self.sample_rate_hz
        if steps > MAX_SAMPLES:
            raise ValueError(f"simulation.sample_rate_hz: t_end x rate = {steps:.3g} samples "
                             f"exceeds {MAX_SAMPLES:.0e}")
        if steps < 1.0 or abs(steps - round(steps)) > SAMPLE_GRID_TOL * max(steps, 1.0):
            raise ValueError(f"simulation.t_end, simulation.sample_rate_hz: {self.t_end} s is "
                             f"not a whole number of samples at {self.sample_rate_hz} Hz")
        if isinstance(self.plant_substeps, bool) or not isinstance(self.plant_substeps, int) \
                or self.plant_substeps < 1:
            raise ValueError(f"simulation.plant_substeps: expected an integer >= 1, "
                             f"got {self.plant_substeps!r}")

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.sample_rate_hz

    @property
    def n_samples(self) -> int:
        """Number of samples including ``t = 0`` and ``t = t_end``."""
        return int(round(self.t_end * self.sample_rate_hz)) + 1


@dataclass(frozen=True, eq=False)
class Scenario:
    """A complete, validated leader-follower synchronization scenario."""

    name: str
    leader: ArmModel
    follower: ArmModel
    path: TrapezoidalPath
    leader_control: LeaderGains
    virtual: VirtualGains
    follower_control: FollowerGains
    initial: InitialState
    simulation: SimSettings = field(default_factory=SimSettings)
    plant: PlantSettings = field(default_factory=PlantSettings)
    sensors: SensorSettings = field(default_factory=SensorSettings)
    actuators: ActuatorSettings = field(default_factory=ActuatorSettings)
    safety: SafetySettings = field(default_factory=SafetySettings)
    link: LinkSettings = field(default_factory=LinkSettings)  # [link] (config_link)
    description: str = ""
    recording: RecordedLeader | None = None  # [leader] source = "recorded" (config_leader)
    mapping: WorkspaceMap = field(default_factory=WorkspaceMap)  # [mapping] (config_mapping)
    controller_follower: ArmModel = field(init=False, repr=False)
    workspace_map: ResolvedMap = field(init=False, repr=False)

    @property
    def realistic(self) -> bool:
        """Whether a non-ODE plant, non-ideal sensors or actuator limits are configured."""
        return (self.plant.backend != "ode" or not self.sensors.ideal
                or self.follower_control.velocity_source != "virtual-manipulator"
                or not self.actuators.ideal or self.safety.faults
                or self.safety.dls_threshold > 0 or self.safety.workspace_margin > 0
                or not self.link.ideal)

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("name: must be a non-empty string")
        check_recorded(self)
        check_link(self)
        object.__setattr__(self, "controller_follower", controller_model(
            self.follower, self.follower_control.model))
        if self.follower_control.law == "adaptive":
            if self.simulation.mode != "sampled":
                raise ValueError("follower_control.law: 'adaptive' updates its estimate at the "
                                 "controller samples; it needs simulation.mode = 'sampled'")
            if not hasattr(self.controller_follower, "regressor"):
                raise ValueError(f"follower_control.law: 'adaptive' needs a regressor, which "
                                 f"{type(self.follower).__name__} arms do not have")
            p = len(self.controller_follower.dynamic_parameters())  # type: ignore[attr-defined]
            if np.size(self.follower_control.adaptation.gamma) not in (1, 3, p):
                raise ValueError(f"follower_control.adaptation.gamma: expected 1, 3 (inertia, "
                                 f"gravity, friction) or {p} numbers")
        check_dimensions(self)  # n != m arms (config_redundancy)
        n = coordinate_count(self.leader)
        for name in ("torque_limit", "torque_rate_limit"):
            size = np.atleast_1d(np.asarray(getattr(self.actuators, name))).size
            if size not in (1, self.follower.n):
                raise ValueError(f"actuators.{name}: expected one number or {self.follower.n}")
        if self.realistic and self.simulation.mode == "continuous":
            raise ValueError("simulation.mode: 'continuous' is the faithful ODE loop; a MuJoCo "
                             "plant, sensors or actuator limits need mode = 'sampled'")
        fs = self.sensors.rate_hz or self.simulation.sample_rate_hz
        over = fs / self.simulation.sample_rate_hz
        if over < 1.0 or abs(over - round(over)) > 1e-9 * over:
            raise ValueError(f"sensors.rate_hz: {fs} Hz must be an integer multiple of the "
                             f"controller rate {self.simulation.sample_rate_hz} Hz")
        if self.plant.backend == "mujoco":
            for side, p2 in (("leader", self.leader), ("follower", self.follower)):
                if side == "leader" and self.recording is not None:
                    continue  # a recorded leader is not simulated
                if not isinstance(p2, Planar2):  # a URDF arm (MuJoCo's URDF import)
                    from armsync.models.mujoco_urdf import check_mujoco_arm

                    check_mujoco_arm(p2, side)
                elif p2.v_s > 0 and (p2.F_s1, p2.F_s2) != (p2.F_c1, p2.F_c2):
                    raise ValueError(f"{side}.v_s: MuJoCo's frictionloss is Coulomb only; "
                                     "a Stribeck peak needs plant.backend = 'ode'")
            ratio = 1.0 / fs / self.plant.timestep
            if abs(ratio - round(ratio)) > 1e-9 * ratio:
                raise ValueError(f"plant.timestep: {self.plant.timestep} s must divide the "
                                 f"sensor period {1.0 / fs} s")
        if self.sensors.jitter_s >= 1.0 / fs:
            raise ValueError("sensors.jitter_s: must be smaller than the sensor period")
        for field_name in ("x_start", "x_end"):
            if len(getattr(self.path, field_name)) != n:
                raise ValueError(f"path.{field_name}: expected {n} numbers, got "
                                 f"{len(getattr(self.path, field_name))}")
        for obj, prefix in ((self.leader_control, "leader_control"), (self.virtual, "virtual"),
                            (self.follower_control, "follower_control"),
                            (self.initial, "initial")):
            if obj.n != n:
                raise ValueError(f"{prefix}: sized for {obj.n} coordinates, the arms have {n}")
        if max(abs(v) for v in self.initial.z or ()) > self.simulation.divergence_bound:
            raise ValueError(f"initial.z: beyond simulation.divergence_bound "
                             f"{self.simulation.divergence_bound:g}")
        object.__setattr__(self, "workspace_map", resolve_map(self))
        if self.recording is not None:
            check_plausible(self.recording, self.leader)
            check_mapped_recording(self)  # A x_m + o in the follower's workspace
        x0, x1 = np.asarray(self.path.x_start), np.asarray(self.path.x_end)
        for lam in np.linspace(0.0, 1.0, PATH_CHECK_POINTS * (self.recording is None)):
            for arm_name, arm, point in (("leader", self.leader, (1.0 - lam) * x0 + lam * x1),
                                         ("follower", self.follower, self.workspace_map.apply(
                                             (1.0 - lam) * x0 + lam * x1))):
                if not arm.reaches(point):
                    raise ValueError(f"path.x_start, path.x_end: the point {point.tolist()} "
                                     f"between them is outside the {arm_name} arm's workspace")
                try:  # a point on the workspace's boundary has no regular IK: singular
                    measure = arm.singularity_measure(arm.inverse_kinematics(point))
                except ValueError:
                    measure = 0.0
                if measure < self.simulation.singular_threshold:
                    raise ValueError(f"path.x_start, path.x_end: the point {point.tolist()} "
                                     f"between them is singular for the {arm_name} arm")
        for field_name, point, arm_name, arm in (
            ("initial.x_m", self.initial.x_m, "leader", self.leader),
            ("initial.x_v", self.initial.x_v, "leader (virtual manipulator)", self.leader),
            ("initial.x", self.initial.x, "follower", self.follower),
        ):
            try:
                q0 = arm.inverse_kinematics(np.asarray(point))
            except ValueError as exc:
                raise ValueError(f"{field_name}: {exc} ({arm_name})") from None
            if arm.singularity_measure(q0) < self.simulation.singular_threshold:
                raise ValueError(f"{field_name}: {list(point)} is a singular configuration of "
                                 f"the {arm_name} arm")
