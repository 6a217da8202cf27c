"""Desired operational-space path of the leader: a line with a trapezoidal speed profile.

Sect. 6 of [1]_ gives the end points, the duration ``t_f`` and a speed limit but not
the acceleration time; ``t_c`` is therefore a named parameter (the paper scenario
uses ``t_c = t_f / 5``, a guess listed in ``docs/assumptions.md``).

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
.. [2] L. Sciavicco and B. Siciliano, *Modelling and Control of Robot Manipulators*,
   McGraw-Hill, 1996, Sect. 5.2 (trapezoidal velocity profile).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba.extending import register_jitable

from armsync.linalg import add, scale
from armsync.models.base import Array


@dataclass(frozen=True)
class TrapezoidalPath:
    """Rectilinear path from ``x_start`` to ``x_end``, at rest before 0 and after ``t_f``.

    The arc length ``s(t)`` accelerates uniformly for ``t_c`` seconds, cruises, and
    decelerates uniformly for the last ``t_c`` seconds before ``t_f``.

    Parameters
    ----------
    x_start, x_end : tuple of float
        End points [m].
    t_f : float
        Duration [s].
    t_c : float
        Acceleration (and deceleration) time, ``0 < t_c <= t_f / 2`` [s].
    v_max : float
        Largest cruise speed allowed [m/s]; a profile that needs more is rejected.
    """

    x_start: tuple[float, ...]
    x_end: tuple[float, ...]
    t_f: float
    t_c: float
    v_max: float
    _unit: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("x_start", "x_end"):
            value = getattr(self, name)
            try:
                if isinstance(value, str):
                    raise TypeError
                object.__setattr__(self, name, tuple(float(v) for v in value))
            except (TypeError, ValueError):
                raise ValueError(f"path.{name}: expected a list of numbers, got {value!r}") \
                    from None
        for name in ("t_f", "t_c", "v_max"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"path.{name}: expected a number, got {value!r}")
        if len(self.x_start) != len(self.x_end):
            raise ValueError("path.x_end: must have the length of path.x_start")
        for name in ("x_start", "x_end"):
            if not all(math.isfinite(v) for v in getattr(self, name)):
                raise ValueError(f"path.{name}: must be finite")
        for name in ("t_f", "t_c", "v_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"path.{name}: must be a finite number > 0, got {value!r}")
        if self.length == 0.0:
            raise ValueError("path.x_end: must differ from path.x_start")
        unit = (np.asarray(self.x_end) - np.asarray(self.x_start)) / self.length
        unit.setflags(write=False)
        object.__setattr__(self, "_unit", unit)
        if self.t_c > self.t_f / 2.0:
            raise ValueError(
                f"path.t_c: {self.t_c} s exceeds t_f/2 = {self.t_f / 2.0} s; the profile "
                "cannot accelerate and decelerate within t_f"
            )
        if self.cruise_speed > self.v_max:
            raise ValueError(
                f"path.v_max: the profile needs a cruise speed of {self.cruise_speed:.6g} m/s, "
                f"above the maximum {self.v_max} m/s"
            )

    @property
    def length(self) -> float:
        """Path length [m]."""
        return math.dist(self.x_start, self.x_end)

    @property
    def cruise_speed(self) -> float:
        """Speed during the cruise phase, ``L / (t_f - t_c)`` [m/s]."""
        return self.length / (self.t_f - self.t_c)

    @property
    def acceleration(self) -> float:
        """Magnitude of the path acceleration during the ramps [m/s^2]."""
        return self.cruise_speed / self.t_c

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the desired acceleration jumps (integrators restart there)."""
        return tuple(sorted({0.0, self.t_c, self.t_f - self.t_c, self.t_f}))

    def phase_at(self, t: float) -> int:
        """Index of the profile piece at ``t``: 0 rest, 1 ramp up, 2 cruise, 3 ramp down, 4 rest.

        Pieces are closed on the left, so at a breakpoint the later piece is chosen.
        """
        return trapezoid_phase(t, self.t_c, self.t_f)

    def arc(self, t: float, phase: int | None = None) -> tuple[float, float, float]:
        """Arc length, speed and acceleration along the path at time ``t``.

        ``phase`` forces the profile piece (see :meth:`phase_at`); an integrator that
        restarts at the breakpoints passes the piece of its segment, so that a stage
        evaluated exactly at a segment end does not see the next piece's acceleration.
        """
        return trapezoid_arc(t, -1 if phase is None else phase, self.t_c, self.t_f,
                             self.length, self.cruise_speed, self.acceleration)

    def __call__(self, t: float, phase: int | None = None) -> tuple[Array, Array, Array]:
        """Desired position, velocity and acceleration ``(x_d, dx_d, ddx_d)`` at ``t``."""
        return line_point(np.asarray(self.x_start), self._unit, *self.arc(t, phase))


@register_jitable
def trapezoid_phase(t: float, t_c: float, t_f: float) -> int:
    """Piece of the trapezoidal profile at ``t`` (0 rest, 1 up, 2 cruise, 3 down, 4 rest)."""
    if t < 0.0:
        return 0
    if t < t_c:
        return 1
    if t < t_f - t_c:
        return 2
    if t < t_f:
        return 3
    return 4


@register_jitable
def trapezoid_arc(t: float, phase: int, t_c: float, t_f: float, L: float, v: float,
                  a: float) -> tuple[float, float, float]:
    """``(s, ds, dds)`` of the trapezoidal profile; ``phase < 0`` picks the piece from ``t``."""
    k = trapezoid_phase(t, t_c, t_f) if phase < 0 else phase
    if k == 0:
        return 0.0, 0.0, 0.0
    if k == 1:
        return 0.5 * a * t * t, a * t, a
    if k == 2:
        return v * (t - 0.5 * t_c), v, 0.0
    if k == 3:
        r = t_f - t
        return L - 0.5 * a * r * r, a * r, -a
    return L, 0.0, 0.0


@register_jitable
def line_point(x_start: Array, unit: Array, s: float, ds: float, dds: float
               ) -> tuple[Array, Array, Array]:
    """``(x_d, dx_d, ddx_d)`` at arc length ``s`` (speed ``ds``, acceleration ``dds``)."""
    return add(x_start, scale(s, unit)), scale(ds, unit), scale(dds, unit)
