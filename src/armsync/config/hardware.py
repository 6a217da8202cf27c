"""Settings of what real hardware puts between the arms and the controllers.

Frozen dataclasses for the scenario tables ``[plant]``, ``[sensors]``, ``[actuators]``
and ``[safety]``. The models themselves are pure functions of :mod:`armsync.control`
(:mod:`~armsync.hardware.sensors`, :mod:`~armsync.hardware.actuators`,
:mod:`~armsync.control.safety`), run by the realistic engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

PlantBackend = Literal["ode", "mujoco"]
VelocitySource = Literal["ideal", "difference"]


def nonneg(value: Any, name: str) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` is a finite number >= 0."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or value < 0:
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class PlantSettings:
    """Which physics integrates the arms in sampled mode.

    ``"ode"``: the model's own joint-space ODE (Eq. (1)), RK4 with
    ``simulation.plant_substeps`` steps per sample. ``"mujoco"``: MuJoCo, with a model
    generated from the same arm description, stepped at ``timestep`` with ``integrator``.
    """

    backend: PlantBackend = "ode"
    timestep: float = 5e-4
    integrator: Literal["RK4", "Euler", "implicit", "implicitfast"] = "RK4"

    def __post_init__(self) -> None:
        if self.backend not in ("ode", "mujoco"):
            raise ValueError(f"plant.backend: expected 'ode' or 'mujoco', got {self.backend!r}")
        nonneg(self.timestep, "plant.timestep")
        if self.timestep == 0:
            raise ValueError("plant.timestep: must be > 0")
        if self.integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
            raise ValueError(f"plant.integrator: unknown MuJoCo integrator {self.integrator!r}")
        if self.backend == "mujoco":
            from importlib.util import find_spec

            if find_spec("mujoco") is None:
                raise ValueError("plant.backend: 'mujoco' needs the optional extra: pip install "
                                 "'armsync[mujoco]'")


@dataclass(frozen=True)
class SensorSettings:
    """Joint-position sensors of both arms (the only measurements the controllers get).

    Parameters
    ----------
    counts_per_rev : int
        Encoder resolution; 0 means ideal (no quantization).
    noise_std : float
        Additive Gaussian noise on each measured joint position [rad].
    drop_probability : float
        Probability that a sample is lost; the controllers then hold the last one.
    delay_s : float
        Constant transport delay of every sample [s].
    jitter_s : float
        Late start of each control update, uniform in ``[0, jitter_s]`` [s]: the new
        torque reaches the plant that much after the nominal instant.
    velocity : {"ideal", "difference"}
        Source of the joint velocities the controllers use (follower's ``dq`` and the
        leader tracker's own): the true ones, or the backward difference of successive
        measured positions over their time difference, low-pass filtered at
        ``velocity_filter_hz`` (first order; 0 = unfiltered).
    seed : int
        Seed of the sensors' random stream (noise, drops, jitter).
    rate_hz : float
        Sampling rate of the sensors, an integer multiple of the controller rate
        (``simulation.sample_rate_hz``); 0 means the controller rate.
    """

    counts_per_rev: int = 0
    noise_std: float = 0.0
    drop_probability: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    velocity: VelocitySource = "ideal"
    velocity_filter_hz: float = 0.0
    seed: int = 0
    rate_hz: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.counts_per_rev, bool) or not isinstance(self.counts_per_rev, int) \
                or self.counts_per_rev < 0:
            raise ValueError(f"sensors.counts_per_rev: expected an integer >= 0, "
                             f"got {self.counts_per_rev!r}")
        for name in ("noise_std", "delay_s", "jitter_s", "velocity_filter_hz", "rate_hz"):
            nonneg(getattr(self, name), f"sensors.{name}")
        nonneg(self.drop_probability, "sensors.drop_probability")
        if self.drop_probability >= 1.0:
            raise ValueError("sensors.drop_probability: must be < 1")
        if self.velocity not in ("ideal", "difference"):
            raise ValueError(f"sensors.velocity: expected 'ideal' or 'difference', "
                             f"got {self.velocity!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"sensors.seed: expected an integer >= 0, got {self.seed!r}")

    @property
    def ideal(self) -> bool:
        """No effect at all: the controllers see the true state."""
        return (self.counts_per_rev == 0 and self.noise_std == 0 and self.drop_probability == 0
                and self.delay_s == 0 and self.jitter_s == 0 and self.velocity == "ideal")

    @property
    def random(self) -> bool:
        """Whether the sensors draw from their random stream, so that ``seed`` matters.

        Noise, drops and jitter draw (``armsync.hardware.sensors.sensor_sample`` and the
        control update's late start); quantization, delay and the velocity differences
        do not.
        """
        return self.noise_std > 0 or self.drop_probability > 0 or self.jitter_s > 0


@dataclass(frozen=True)
class ActuatorSettings:
    """Torque saturation and torque-rate limit per joint, for both arms (same drives).

    ``torque_limit`` [N m] and ``torque_rate_limit`` [N m/s]: a number for every joint, a
    list per joint, or 0 for none.
    """

    torque_limit: Any = 0.0
    torque_rate_limit: Any = 0.0

    def __post_init__(self) -> None:
        for name in ("torque_limit", "torque_rate_limit"):
            arr = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValueError(f"actuators.{name}: expected numbers >= 0 (0 = no limit)")

    @property
    def ideal(self) -> bool:
        """No limit configured."""
        return not (np.any(np.asarray(self.torque_limit, dtype=float) > 0)
                    or np.any(np.asarray(self.torque_rate_limit, dtype=float) > 0))


@dataclass(frozen=True)
class SafetySettings:
    """Runtime safety of the embeddable controller (scenario table ``[safety]``).

    Parameters
    ----------
    leader_timeout_s : float
        After this long without a valid leader sample the follower enters safe mode
        (latched until ``reset()``): ``tau = g(q) - stop_damping * dq``, a damped stop
        holding against gravity [s].
    stop_damping : float
        Joint damping of the safe-mode stop [N m s/rad].
    dls_threshold : float
        Damped least squares: when the smallest singular value of a Jacobian that the
        laws invert (J_m(q_v) in (10), the follower's J in (3)) is below this, the
        inverse is ``J^T (J J^T + lambda^2 I)^-1`` with ``lambda^2 = thr^2 - sigma_min^2``;
        at or above it, the plain inverse exactly. 0 disables it (the faithful default).
    workspace_margin : float
        For two-link followers, the virtual manipulator's position is clamped to the
        follower's reach minus this margin before (21), so that a leader outside the
        follower's workspace gives a bounded target [m]; 0 disables it.
    fault_leader_nan_s : list of float
        Fault injection on the link from the leader's encoders to the follower side: the
        controller samples nearest these times receive NaN (the leader's own tracker is
        not affected).
    fault_leader_gap_s : list of [t0, t1]
        Fault injection on that link: no leader sample reaches the follower side in these
        intervals.
    """

    leader_timeout_s: float = 0.02
    stop_damping: float = 200.0
    dls_threshold: float = 0.0
    workspace_margin: float = 0.0
    fault_leader_nan_s: tuple[float, ...] = ()
    fault_leader_gap_s: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        for name in ("leader_timeout_s", "stop_damping", "dls_threshold", "workspace_margin"):
            nonneg(getattr(self, name), f"safety.{name}")
        if self.leader_timeout_s == 0:
            raise ValueError("safety.leader_timeout_s: must be > 0")
        try:
            nan = tuple(float(v) for v in self.fault_leader_nan_s)
            gaps = tuple((float(a), float(b)) for a, b in self.fault_leader_gap_s)
        except (TypeError, ValueError):
            raise ValueError("safety.fault_leader_*: expected times [s] and [t0, t1] pairs") \
                from None
        if any(b <= a for a, b in gaps):
            raise ValueError("safety.fault_leader_gap_s: each interval needs t1 > t0")
        object.__setattr__(self, "fault_leader_nan_s", nan)
        object.__setattr__(self, "fault_leader_gap_s", gaps)

    @property
    def faults(self) -> bool:
        """Whether any fault is injected."""
        return bool(self.fault_leader_nan_s or self.fault_leader_gap_s)
