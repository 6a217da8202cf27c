"""Plant backends for the sampled-data loop: the model's own ODE, or MuJoCo.

Both integrate one arm with a held joint torque. The MuJoCo model is generated from the
same arm description; MuJoCo's armature is diagonal only, so for the two-link arm the
rotor terms ``I_m2`` of ``M11`` and the coupling ``k_r2 I_m2`` of ``M12`` cannot be
represented exactly: the generated model keeps ``I_m2`` on link 1 (as a rigid inertia)
and ``k_r^2 I_m`` as armature, and loses only the coupling ``k_r2 I_m2 = 0.1 kg m^2``
(docs/realistic.md shows its size). A URDF arm is MuJoCo's import of the same URDF
(:func:`armsync.models.mujoco_urdf.urdf_mujoco_model`). MuJoCo resets the state silently on
instability, so :class:`MujocoPlant` checks its warnings after every step and raises instead.
A recorded leader has no plant: :class:`StillArm` stands in for it.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from armsync.errors import InputError
from armsync.models.base import ArmModel, Array
from armsync.models.integrate import make_rk4
from armsync.models.opspace import joint_acceleration
from armsync.models.planar2 import Planar2


class PlantInstability(RuntimeError):
    """The physics engine reported an instability on ``arm`` (the message says which)."""

    def __init__(self, message: str, arm: str) -> None:
        super().__init__(message)
        self.arm = arm


class Plant(Protocol):
    """One arm's physics: joint state, advanced with a held torque."""

    @property
    def q(self) -> Array:
        """Joint positions."""
        ...

    @property
    def dq(self) -> Array:
        """Joint velocities."""
        ...

    def step(self, tau: Array, h: float) -> None:
        """Advance by ``h`` seconds with the joint torque ``tau`` held."""
        ...


#: RK4 of Eq. (1) for any ArmModel object (the numpy path of the one plant step).
numpy_rk4 = make_rk4(joint_acceleration)


class OdePlant:
    """RK4 on Eq. (1) of ``model`` with ``substeps`` steps per call.

    The step is :func:`armsync.models.integrate.make_rk4` of the model's forward dynamics:
    compiled (:func:`armsync.fast.planar2.plant_rk4`) for a two-link arm when
    ``compiled`` is left true, the same source in numpy otherwise.
    """

    def __init__(self, model: ArmModel, q: Array, dq: Array, substeps: int,
                 compiled: bool = True) -> None:
        self.model, self.substeps = model, substeps
        self._q, self._dq = q.copy(), dq.copy()
        self._c: Any = model
        self._rk4: Any = numpy_rk4
        if compiled and isinstance(model, Planar2):
            from armsync.fast import planar2

            self._rk4, self._c = planar2.plant_rk4, model.coeffs

    @property
    def q(self) -> Array:
        """Joint positions."""
        return self._q

    @property
    def dq(self) -> Array:
        """Joint velocities."""
        return self._dq

    def step(self, tau: Array, h: float) -> None:
        """Classical RK4, ``substeps`` steps of ``h / substeps``, ``tau`` held."""
        q, dq = self._rk4(self._c, self._q, self._dq, np.asarray(tau, dtype=float), h,
                          self.substeps)
        self._q, self._dq = np.array(q), np.array(dq)


class StillArm(OdePlant):
    """An arm that is not simulated (a recorded leader): its state stays the initial one.

    The realistic loop's encoders still sample it, so the random draws are those of a
    simulated arm; nothing reads those samples. Its ``step`` refuses: nothing moves it.
    """

    def __init__(self, q: Array, dq: Array, name: str) -> None:
        self.name = name
        self._q, self._dq = q.copy(), dq.copy()

    def step(self, tau: Array, h: float) -> None:
        """Refused: a recorded leader has no plant."""
        raise TypeError(f"{self.name}: a recorded leader is not simulated; nothing steps it")


def planar2_mjcf(p: Planar2, timestep: float, integrator: str) -> str:
    """MJCF of the two-link arm: hinges about z, gravity along -y, damping = friction.

    Link 1 and motor 2 (mass ``m_m2`` and rotor ``I_m2`` at ``a1``) form one rigid
    inertia; the reflected rotor inertias ``k_r^2 I_m`` are the joints' armature; link 2
    carries the payload (:meth:`Planar2.link2_with_payload`); the Coulomb levels
    ``F_c`` are MuJoCo's ``frictionloss`` (a Stribeck peak has no MuJoCo equivalent:
    the scenario refuses it on this plant); the joint stops are MuJoCo's soft ``range``
    limits with its default impedance (the ODE plant's are a spring-damper).
    """
    m1 = p.m_l1 + p.m_m2
    c1 = (p.m_l1 * p.l1 + p.m_m2 * p.a1) / m1
    i1 = p.I_l1 + p.m_l1 * (p.l1 - c1) ** 2 + p.I_m2 + p.m_m2 * (p.a1 - c1) ** 2
    f1, f2 = p.joint_friction()
    m2, l2, I2 = p.link2_with_payload()

    def stop(lo: float, hi: float) -> str:  # MuJoCo's soft limit (its default impedance);
        if not (math.isfinite(lo) or math.isfinite(hi)):  # a missing side: far away, as
            return ""  # MuJoCo's range takes no inf
        lo, hi = max(lo, -1e6), min(hi, 1e6)
        return f' limited="true" range="{lo!r} {hi!r}"'

    def inertial(pos: float, mass: float, izz: float) -> str:
        izz = max(izz, 1e-9)
        return (f'<inertial pos="{pos!r} 0 0" mass="{mass!r}" '
                f'diaginertia="{izz!r} {izz!r} {izz!r}"/>')

    return (
        '<mujoco model="planar2"><compiler angle="radian"/>'
        f'<option timestep="{timestep!r}" integrator="{integrator}" '
        f'gravity="0 {-p.g0!r} 0"/><worldbody><body name="link1">'
        f'<joint name="j1" type="hinge" axis="0 0 1" damping="{f1!r}" '
        f'frictionloss="{p.F_c1!r}" armature="{p.k_r1**2 * p.I_m1!r}"'
        f'{stop(p.q1_min, p.q1_max)}/>{inertial(c1, m1, i1)}'
        f'<body name="link2" pos="{p.a1!r} 0 0"><joint name="j2" type="hinge" axis="0 0 1" '
        f'damping="{f2!r}" frictionloss="{p.F_c2!r}" armature="{p.k_r2**2 * p.I_m2!r}"'
        f'{stop(p.q2_min, p.q2_max)}/>'
        f'{inertial(l2, m2, I2)}</body></body></worldbody>'
        '<actuator><motor joint="j1"/><motor joint="j2"/></actuator></mujoco>')


class MujocoPlant:
    """A MuJoCo model of one arm, stepped at its own timestep with the torque held."""

    def __init__(self, xml: Any, q: Array, dq: Array, name: str) -> None:
        import mujoco

        self._mj = mujoco
        self.name = name  # ``xml``: MJCF text, or a compiled ``MjModel``
        self.model = mujoco.MjModel.from_xml_string(xml) if isinstance(xml, str) else xml
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = q
        self.data.qvel[:] = dq
        mujoco.mj_forward(self.model, self.data)
        self._warn = np.array(self.data.warning.number)

    @property
    def q(self) -> Array:
        """Joint positions (a copy)."""
        return np.array(self.data.qpos)

    @property
    def dq(self) -> Array:
        """Joint velocities (a copy)."""
        return np.array(self.data.qvel)

    def new_warnings(self) -> list[str]:
        """Names of the MuJoCo warnings whose counters rose since the plant was made."""
        warn = np.array(self.data.warning.number)
        names = sorted((v.value, k) for k, v in self._mj.mjtWarning.__members__.items())
        return [k for v, k in names if v < warn.size and warn[v] > self._warn[v]]

    def warning_message(self, hit: list[str]) -> str:
        """The failure text for the warnings ``hit``."""
        return (f"MuJoCo warning {', '.join(hit)} on the {self.name} arm (MuJoCo would reset "
                "the state silently)")

    @property
    def warning_baseline(self) -> Array:
        """The warning counters when the plant was made."""
        return self._warn

    def mass_matrix(self) -> Array:
        """MuJoCo's joint-space inertia at the current state (``mj_fullM``)."""
        n = self.model.nv
        M = np.zeros((n, n))
        self._mj.mj_fullM(self.model, self.data, M)
        return M

    def step(self, tau: Array, h: float) -> None:
        """``round(h / timestep)`` MuJoCo steps; raises :class:`PlantInstability` on warnings."""
        steps = max(1, int(round(h / self.model.opt.timestep)))
        self.data.ctrl[:] = tau
        self._mj.mj_step(self.model, self.data, nstep=steps)
        # warning counters accumulate over the substeps, so one check per call sees any
        hit = self.new_warnings()
        if hit:
            raise PlantInstability(self.warning_message(hit), self.name)
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            raise PlantInstability(f"non-finite MuJoCo state on the {self.name} arm", self.name)


def make_plant(model: ArmModel, q: Array, dq: Array, *, backend: str, timestep: float,
               integrator: str, substeps: int, name: str) -> Plant:
    """The plant of one arm for the configured backend."""
    if backend == "ode":
        return OdePlant(model, q, dq, substeps)
    if not math.isfinite(timestep) or timestep <= 0:
        raise InputError("plant.timestep: must be > 0")
    if isinstance(model, Planar2):
        return MujocoPlant(planar2_mjcf(model, timestep, integrator), q, dq, name)
    from armsync.models.pinocchio_arm import PinocchioArm

    if not isinstance(model, PinocchioArm):
        raise InputError(f"plant.backend: 'mujoco' is generated for two-link and URDF arms, "
                         f"not {type(model).__name__}")
    from armsync.models.mujoco_urdf import urdf_mujoco_model

    try:
        mj_model = urdf_mujoco_model(model, timestep, integrator)
    except ValueError as exc:
        raise InputError(f"{name}.{exc}") from None
    return MujocoPlant(mj_model, q, dq, name)
