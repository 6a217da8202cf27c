"""Closed-form two-link planar arm with motors (Sciavicco & Siciliano).

The model is the two-link planar arm of [2]_ (Sect. 4.7 / 6.7 of the 1996 edition,
Sect. 7.3.2 of the 2009 edition): motor 1 at the base, motor 2 at the tip of link 1,
rotor inertias reflected through the gear ratios including the coupling term
``k_r2 I_m2`` in ``M12``. The arm moves in a vertical plane with gravity along ``-y``.

The hot path is a set of pure functions of a packed coefficient vector ``c`` and the
joint state, written so that they can be compiled later (numba) unchanged.

References
----------
.. [1] E. Kyrkjebø and K. Y. Pettersen, "Operational space synchronization of two
   robot manipulators through a virtual velocity estimate", Proc. 46th IEEE CDC, 2007.
.. [2] L. Sciavicco and B. Siciliano, *Modelling and Control of Robot Manipulators*,
   McGraw-Hill, 1996.
.. [3] J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators",
   Int. J. Robotics Research 6(3), 1987.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import ClassVar, Literal

import numpy as np
from numba.extending import register_jitable

from armsync.linalg import mat22, vec2
from armsync.models.base import Array
from armsync.models.planar2_plant import friction_torque, limit_torque, regressor

Drive = Literal["voltage", "torque"]

# Indices into the packed coefficient vector used by the pure functions below.
_A1, _A2, _B11, _B12, _B22, _MLA, _G1, _G2, _F1, _F2 = range(10)
_LIMITS = ("q1_min", "q1_max", "q2_min", "q2_max")  # joint positions: any sign, +-inf
_RATINGS = ("tau_max1", "tau_max2")  # joint torque ratings: > 0, inf for none


@register_jitable
def fk(c: Array, q: Array) -> Array:
    """Tip position ``x = d(q)``, Eq. (5)."""
    a1, a2 = c[_A1], c[_A2]
    q12 = q[0] + q[1]
    return vec2(a1 * math.cos(q[0]) + a2 * math.cos(q12),
                a1 * math.sin(q[0]) + a2 * math.sin(q12))


@register_jitable
def jacobian(c: Array, q: Array) -> Array:
    """Analytical Jacobian, Eq. (2)."""
    a1, a2 = c[_A1], c[_A2]
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    return mat22(-a1 * s1 - a2 * s12, -a2 * s12,
                 a1 * c1 + a2 * c12, a2 * c12)


@register_jitable
def jacobian_dot(c: Array, q: Array, dq: Array) -> Array:
    """Time derivative of the Jacobian along ``dq``."""
    a1, a2 = c[_A1], c[_A2]
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    w1, w12 = dq[0], dq[0] + dq[1]
    return mat22(-a1 * c1 * w1 - a2 * c12 * w12, -a2 * c12 * w12,
                 -a1 * s1 * w1 - a2 * s12 * w12, -a2 * s12 * w12)


@register_jitable
def mass_matrix(c: Array, q: Array) -> Array:
    """Joint-space inertia matrix of [2]_ (``B(q)`` there)."""
    cos2 = math.cos(q[1])
    b11 = c[_B11] + 2.0 * c[_MLA] * cos2
    b12 = c[_B12] + c[_MLA] * cos2
    return mat22(b11, b12, b12, c[_B22])


@register_jitable
def coriolis_matrix(c: Array, q: Array, dq: Array) -> Array:
    """Christoffel-consistent Coriolis matrix, so that ``dM/dt - 2C`` is skew-symmetric."""
    h = -c[_MLA] * math.sin(q[1])
    return mat22(h * dq[1], h * (dq[0] + dq[1]), -h * dq[0], 0.0)


@register_jitable
def gravity(c: Array, q: Array) -> Array:
    """Generalized gravity torques for gravity along ``-y``."""
    g2 = c[_G2] * math.cos(q[0] + q[1])
    return vec2(c[_G1] * math.cos(q[0]) + g2, g2)


@register_jitable
def friction_matrix(c: Array) -> Array:
    """Diagonal joint viscous-friction matrix."""
    return mat22(c[_F1], 0.0, 0.0, c[_F2])


@register_jitable
def kinematics(c: Array, q: Array) -> tuple[Array, Array]:
    """``(x, J)`` at ``q``: what the virtual manipulator needs of the leader."""
    return fk(c, q), jacobian(c, q)


@register_jitable
def terms(c: Array, q: Array, dq: Array) -> tuple[Array, Array, Array, Array, Array, Array,
                                                  Array]:
    """``(x, J, dJ, M, C, F, g)`` at ``(q, dq)``: everything a law or the plant needs."""
    return (fk(c, q), jacobian(c, q), jacobian_dot(c, q, dq), mass_matrix(c, q),
            coriolis_matrix(c, q, dq), friction_matrix(c), gravity(c, q))


@register_jitable
def joint_terms(c: Array, q: Array, dq: Array) -> tuple[Array, Array, Array, Array, Array]:
    """``(M, C, F, g, f)`` at ``(q, dq)``: what the plant, Eq. (1), needs.

    ``f`` is what the plant feels beyond (1): the friction outside Assumption 1
    (:func:`friction_torque`) and the joint stops (:func:`limit_torque`), zero unless set.
    """
    f1, f2 = friction_torque(c, dq), limit_torque(c, q, dq)
    return (mass_matrix(c, q), coriolis_matrix(c, q, dq), friction_matrix(c), gravity(c, q),
            vec2(f1[0] + f2[0], f1[1] + f2[1]))


@register_jitable
def singularity_measure(c: Array, q: Array) -> float:
    """``|sin q2|``: zero when the arm is stretched out or folded back."""
    return abs(math.sin(q[1]))


@dataclass(frozen=True)
class Planar2:
    """Two-link planar arm with motors; ``Planar2()`` is the paper's leader arm.

    Parameters follow the names of Sect. 6 of [1]_; every one can be overridden by
    keyword, e.g. ``Planar2(a1=1.2, a2=1.2)`` is the paper's follower.

    Parameters
    ----------
    a1, a2 : float
        Link lengths [m].
    l1, l2 : float
        Distances from the joints to the link centres of mass [m].
    m_l1, m_l2 : float
        Link masses [kg].
    I_l1, I_l2 : float
        Link inertias about their centres of mass [kg m^2].
    k_r1, k_r2 : float
        Gear reduction ratios.
    m_m1, m_m2 : float
        Motor masses [kg]; motor 2 sits at the tip of link 1 (motor 1 at the base
        does not move and so does not enter the dynamics).
    I_m1, I_m2 : float
        Rotor inertias [kg m^2].
    F_m1, F_m2 : float
        Motor viscous friction [N m s/rad].
    R_a1, R_a2 : float
        Armature resistances [ohm].
    k_t1, k_t2 : float
        Torque constants [N m/A].
    k_v1, k_v2 : float
        Back-EMF constants [V s/rad].
    g0 : float
        Gravity acceleration along ``-y`` [m/s^2].
    F_c1, F_c2, F_s1, F_s2, v_s, v_eps : float
        Joint friction outside Assumption 1 (:mod:`armsync.models.friction`): Coulomb
        levels [N m], Stribeck static levels [N m] and velocity [rad/s] (``v_s = 0``:
        no Stribeck peak), and the smoothing velocity of the sign [rad/s]. Zero by
        default; only the plant feels them (the paper's law has no term for them).
    m_p, d_p, I_p : float
        A payload at the tip: mass [kg], centre of mass beyond the tip along link 2 [m],
        inertia about its centre of mass [kg m^2]. It is lumped into link 2.
    q1_min, q1_max, q2_min, q2_max : float
        Joint stops [rad] (``-inf``/``inf``: none), felt by the plant only: a spring
        ``k_limit`` [N m/rad] and damper ``d_limit`` [N m s/rad] beyond them.
    tau_max1, tau_max2 : float
        Joint torque ratings [N m] (``inf``: none given). Not a limit: a run reports
        where its torques exceed them (``metrics.json``, the summary).
    drive : {"voltage", "torque"}
        ``"voltage"``: joint viscous friction ``k_r^2 (F_m + k_t k_v / R_a)`` (the
        back-EMF damping of a voltage-driven motor, [2]_ Sect. 6.7); ``"torque"``:
        ``k_r^2 F_m`` (current-driven motor, no back-EMF damping).
    """

    kind: ClassVar[str] = "planar2"

    a1: float = 1.0
    a2: float = 1.0
    l1: float = 0.5
    l2: float = 0.5
    m_l1: float = 50.0
    m_l2: float = 50.0
    I_l1: float = 10.0
    I_l2: float = 10.0
    k_r1: float = 100.0
    k_r2: float = 100.0
    m_m1: float = 5.0
    m_m2: float = 5.0
    I_m1: float = 0.001
    I_m2: float = 0.001
    F_m1: float = 0.001
    F_m2: float = 0.001
    R_a1: float = 10.0
    R_a2: float = 10.0
    k_t1: float = 2.0
    k_t2: float = 2.0
    k_v1: float = 2.0
    k_v2: float = 2.0
    g0: float = 9.81
    F_c1: float = 0.0
    F_c2: float = 0.0
    F_s1: float = 0.0
    F_s2: float = 0.0
    v_s: float = 0.0
    v_eps: float = 0.01
    m_p: float = 0.0
    d_p: float = 0.0
    I_p: float = 0.0
    q1_min: float = -math.inf
    q1_max: float = math.inf
    q2_min: float = -math.inf
    q2_max: float = math.inf
    k_limit: float = 1e5
    d_limit: float = 1e3
    tau_max1: float = math.inf
    tau_max2: float = math.inf
    drive: Drive = "voltage"
    coeffs: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("drive", "coeffs"):
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"Planar2.{f.name}: expected a number, got {value!r}")
            if f.name in _LIMITS:
                if math.isnan(value):
                    raise ValueError(f"Planar2.{f.name}: must be a number or +-inf")
                continue
            if f.name in _RATINGS:
                if not value > 0.0:
                    raise ValueError(f"Planar2.{f.name}: must be > 0 (inf: none), got {value!r}")
                continue
            if not math.isfinite(value):
                raise ValueError(f"Planar2.{f.name}: must be finite, got {value!r}")
            if f.name in ("a1", "a2", "R_a1", "R_a2") and value <= 0.0:
                raise ValueError(f"Planar2.{f.name}: must be > 0, got {value!r}")
            if value < 0.0:
                raise ValueError(f"Planar2.{f.name}: must be >= 0, got {value!r}")
        if self.drive not in ("voltage", "torque"):
            raise ValueError(f"Planar2.drive: expected 'voltage' or 'torque', got {self.drive!r}")
        for j in (1, 2):
            if not getattr(self, f"q{j}_min") < getattr(self, f"q{j}_max"):
                raise ValueError(f"Planar2.q{j}_max: must be > q{j}_min")
        try:
            coeffs = self._pack()
        except OverflowError:
            coeffs = np.full(1, np.inf)
        if not np.all(np.isfinite(coeffs[:16])):  # e.g. a1 = 1e308: a1**2 overflows
            big = max((f.name for f in fields(self)
                       if f.name not in (*_LIMITS, *_RATINGS, "drive", "coeffs")),
                      key=lambda name: abs(getattr(self, name)))
            raise ValueError(f"Planar2.{big}: {getattr(self, big)!r} is too large: the arm's "
                             "dynamic terms overflow")
        object.__setattr__(self, "coeffs", coeffs)
        for q2 in np.linspace(0.0, 2.0 * math.pi, 73):
            if np.min(np.linalg.eigvalsh(self.mass_matrix(np.array([0.0, q2])))) <= 0.0:
                raise ValueError("Planar2.m_l1: the masses and inertias give a mass matrix that "
                                 f"is not positive definite (at q2 = {q2:.3g} rad)")

    def link2_with_payload(self) -> tuple[float, float, float]:
        """``(mass, centre of mass from joint 2, inertia about it)`` of link 2 + payload."""
        m2 = self.m_l2 + self.m_p
        if self.m_p == 0.0 or m2 == 0.0:
            return self.m_l2, self.l2, self.I_l2 + self.I_p
        r_p = self.a2 + self.d_p
        l2 = (self.m_l2 * self.l2 + self.m_p * r_p) / m2
        I2 = (self.I_l2 + self.m_l2 * (self.l2 - l2) ** 2 + self.I_p
              + self.m_p * (r_p - l2) ** 2)  # parallel axes
        return m2, l2, I2

    def _pack(self) -> Array:
        a1, a2, l1 = self.a1, self.a2, self.l1
        m_l2, l2, I_l2 = self.link2_with_payload()
        b11 = (self.I_l1 + self.m_l1 * l1**2 + self.k_r1**2 * self.I_m1 + I_l2
               + m_l2 * (a1**2 + l2**2) + self.I_m2 + self.m_m2 * a1**2)
        b12 = I_l2 + m_l2 * l2**2 + self.k_r2 * self.I_m2
        b22 = I_l2 + m_l2 * l2**2 + self.k_r2**2 * self.I_m2
        mla = m_l2 * a1 * l2
        g1 = (self.m_l1 * l1 + self.m_m2 * a1 + m_l2 * a1) * self.g0
        g2 = m_l2 * l2 * self.g0
        f1, f2 = self.joint_friction()
        c = np.array([a1, a2, b11, b12, b22, mla, g1, g2, f1, f2, self.F_c1, self.F_c2,
                      self.F_s1, self.F_s2, self.v_s, self.v_eps, self.q1_min, self.q1_max,
                      self.q2_min, self.q2_max, self.k_limit, self.d_limit], dtype=float)
        c.setflags(write=False)
        return c

    def joint_friction(self) -> tuple[float, float]:
        """Viscous friction at the two joints for the selected drive [N m s/rad]."""
        if self.drive == "voltage":
            return (self.k_r1**2 * (self.F_m1 + self.k_t1 * self.k_v1 / self.R_a1),
                    self.k_r2**2 * (self.F_m2 + self.k_t2 * self.k_v2 / self.R_a2))
        return (self.k_r1**2 * self.F_m1, self.k_r2**2 * self.F_m2)

    @property
    def n(self) -> int:
        """Number of joints (2)."""
        return 2

    def dynamic_parameters(self) -> Array:
        """``theta`` of :func:`regressor`: the values of :data:`PARAMETERS` (a copy)."""
        return np.array(self.coeffs[2:12])

    def regressor(self, q: Array, dq: Array, v: Array, a: Array) -> tuple[Array, Array]:
        """``(Y, known)`` of :func:`regressor` at this state."""
        return regressor(self.coeffs, q, dq, v, a)

    def friction_torque(self, dq: Array) -> Array:
        """Coulomb and Stribeck joint friction at ``dq`` (:func:`friction_torque`)."""
        return friction_torque(self.coeffs, dq)

    @property
    def torque_rating(self) -> Array:
        """``(tau_max1, tau_max2)`` [N m]."""
        return np.array([self.tau_max1, self.tau_max2])

    def stop_torque(self, q: Array, dq: Array) -> Array:
        """The joint stops' reaction at ``(q, dq)`` (:func:`limit_torque`)."""
        return limit_torque(self.coeffs, q, dq)

    def fk(self, q: Array) -> Array:
        """Tip position ``x = d(q)``, Eq. (5)."""
        return fk(self.coeffs, q)

    def jacobian(self, q: Array) -> Array:
        """Analytical Jacobian, Eq. (2)."""
        return jacobian(self.coeffs, q)

    def jacobian_dot(self, q: Array, dq: Array) -> Array:
        """Time derivative of the Jacobian along ``dq``."""
        return jacobian_dot(self.coeffs, q, dq)

    def mass_matrix(self, q: Array) -> Array:
        """Joint-space inertia matrix."""
        return mass_matrix(self.coeffs, q)

    def coriolis_matrix(self, q: Array, dq: Array) -> Array:
        """Christoffel-consistent Coriolis matrix."""
        return coriolis_matrix(self.coeffs, q, dq)

    def gravity(self, q: Array) -> Array:
        """Generalized gravity torques."""
        return gravity(self.coeffs, q)

    def friction_matrix(self, q: Array) -> Array:
        """Joint viscous-friction matrix (independent of ``q`` here)."""
        return friction_matrix(self.coeffs)

    def singularity_measure(self, q: Array) -> float:
        """``|sin q2|``: zero when the arm is stretched out or folded back."""
        return singularity_measure(self.coeffs, q)

    def reaches(self, x: Array) -> bool:
        """Whether ``x`` lies in the annulus ``|a1 - a2| <= |x| <= a1 + a2``."""
        r = math.hypot(x[0], x[1])
        return abs(self.a1 - self.a2) <= r <= self.a1 + self.a2

    def link_points(self, q: Array) -> Array:
        """Base, elbow and tip as rows of a ``(3, 3)`` array, ``z = 0``.

        The elbow is at ``a1 (cos q1, sin q1)``, the tip at :meth:`fk`.
        """
        tip = fk(self.coeffs, q)
        return np.array([[0.0, 0.0, 0.0],
                         [self.a1 * math.cos(q[0]), self.a1 * math.sin(q[0]), 0.0],
                         [tip[0], tip[1], 0.0]])

    def inverse_kinematics(self, x: Array) -> Array:
        """Joint positions reaching ``x`` with the elbow ``q2`` in ``(0, pi)``.

        Raises
        ------
        ValueError
            If ``x`` is outside the workspace or on its boundary (singular).
        """
        a1, a2 = self.a1, self.a2
        c2 = (x[0] ** 2 + x[1] ** 2 - a1**2 - a2**2) / (2.0 * a1 * a2)
        if not -1.0 < c2 < 1.0:
            raise ValueError(
                f"position {list(map(float, x))} is outside the open workspace of a "
                f"two-link arm with a1={a1}, a2={a2}"
            )
        s2 = math.sqrt(1.0 - c2 * c2)
        q2 = math.atan2(s2, c2)
        q1 = math.atan2(x[1], x[0]) - math.atan2(a2 * s2, a1 + a2 * c2)
        return np.array([q1, q2])
