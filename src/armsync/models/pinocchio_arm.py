r"""Arms from URDF through Pinocchio, in operational coordinates of dimension m <= n.

Joint-space terms come from Pinocchio: ``crba`` (inertia), ``computeCoriolisMatrix``
(Christoffel-consistent ``C``), ``computeGeneralizedGravity``, the frame Jacobian and
its time variation in the ``LOCAL_WORLD_ALIGNED`` frame. Viscous joint friction and
rotor inertia (diagonal armature, as Pinocchio models it) come from the scenario.

Operational coordinates (:mod:`armsync.models.coordinates`: a name or a list of pose
components; ``m <= n``, and ``m < n`` makes the arm redundant):

``"pose-zyx"`` (m = 6)
    Position of the frame origin in the base frame, then the ZYX Euler angles
    ``(alpha, beta, gamma)`` of ``R_ref^T R`` (``R = R_ref Rz(alpha) Ry(beta) Rx(gamma)``),
    where ``R_ref`` is a fixed reference orientation given by the scenario, so that the
    angles stay near zero along the task. Angular velocity ``omega`` (base frame) maps
    to Euler rates by ``dphi = T(phi)^-1 R_ref^T omega`` with
    ``T = [[0, -sa, ca cb], [0, ca, sa cb], [1, 0, -sb]]``, singular at ``cos(beta) = 0``.
``"position"``, ``"position-yaw"``, a list such as ``["x", "y", "z", "pitch"]``
    The rows of the pose's ``x``, ``J``, ``dJ``.
``"planar-xy"`` (m = 2) and ``"planar-xyphi"`` (m = 3)
    For arms whose joints all turn about the base z axis: the frame's ``(x, y)`` and, for
    m = 3, its rotation angle about z.

Joints can also be removed with ``lock_joints`` (locked at the given positions); an arm
with fewer joints than coordinates is rejected, naming the coordinates to drop.

References
----------
.. [1] J. Carpentier et al., "The Pinocchio C++ library", IEEE/SICE SII, 2019.
.. [2] B. Siciliano, L. Sciavicco, L. Villani, G. Oriolo, *Robotics: Modelling,
   Planning and Control*, Springer, 2009, Sect. 3.6 (analytical Jacobian).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
import pinocchio as pin

from armsync.models import pinocchio_dynamics as dyn
from armsync.models.base import Array
from armsync.models.coordinates import check_joint_count, coordinate_dim, normalized, pose_rows
from armsync.models.friction import friction_vector
from armsync.models.pose import (
    Rows,
    coordinate_kinematics,
    coordinate_singularity,
    coordinate_terms,
    coordinates_of,
    matrix_from_zyx,
    zyx_from_matrix,
)
from armsync.models.robots import ROBOTS, resolve_urdf, robots_dir

__all__ = ["ROBOTS", "PinocchioArm", "matrix_from_zyx", "resolve_urdf", "robots_dir",
           "zyx_from_matrix"]

Coordinates = Literal["pose-zyx", "position", "position-yaw", "planar-xy", "planar-xyphi"]

#: Newton iterations and tolerance of the numerical inverse kinematics.
IK_ITERATIONS = 200
IK_TOL = 1e-12
#: Largest Newton step in joint space [rad], for robustness far from the solution.
IK_MAX_STEP = 0.3
#: Distance under which two points of :meth:`PinocchioArm.link_points` are one [m].
LINK_POINT_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class PinocchioArm:
    """An arm loaded from URDF, with Pinocchio's joint-space terms.

    Parameters
    ----------
    urdf : str
        A short name of :data:`ROBOTS` (example-robot-data) or a URDF path.
    frame : str
        End-effector frame (``"tool0"`` for the UR arms).
    coordinates : str or list of str
        Operational coordinates (module docstring): at most as many as joints.
    joint_friction : float or list of float
        Viscous friction per joint [N m s/rad].
    armature : float or list of float
        Reflected rotor inertia per joint, added to the diagonal of ``M`` [kg m^2].
    base_gravity : list of 3 float
        Gravity acceleration in the base frame [m/s^2].
    lock_joints : dict of str to float
        Joints removed from the model, locked at the given position [rad].
    q_seed : list of float
        Start of the numerical inverse kinematics: selects the branch (elbow, wrist).
    orientation_reference : list of 3 float
        ZYX Euler angles of ``R_ref`` in the base frame (``"pose-zyx"`` only).
    mass_scale : float or dict of str to float
        Factor (> 0) on every body's inertia, or per joint name (its body; others 1).
    payload_mass, payload_com, payload_inertia : float, 3 float, 3 float
        Payload on ``frame`` (after ``mass_scale``): [kg], centre of mass in the frame [m],
        principal moments about it in the frame's axes [kg m^2].
    coulomb, stribeck, stribeck_velocity, friction_smoothing : float or list of float
        Levels [N m] (``stribeck=None``: no peak) and velocities of :meth:`friction_torque`.
    """

    kind: ClassVar[str] = "urdf"

    urdf: str
    frame: str
    coordinates: Coordinates | tuple[str, ...] = "pose-zyx"
    joint_friction: Any = 0.0
    armature: Any = 0.0
    base_gravity: tuple[float, ...] = (0.0, 0.0, -9.81)
    lock_joints: dict[str, float] = field(default_factory=dict)
    q_seed: tuple[float, ...] | None = None
    orientation_reference: tuple[float, ...] = (0.0, 0.0, 0.0)
    mass_scale: Any = 1.0
    payload_mass: float = 0.0
    payload_com: tuple[float, ...] = (0.0, 0.0, 0.0)
    payload_inertia: tuple[float, ...] = (0.0, 0.0, 0.0)
    coulomb: Any = 0.0
    stribeck: Any = None
    stribeck_velocity: float = 0.0
    friction_smoothing: float = 0.01
    _model: Any = field(init=False, repr=False)
    _data: Any = field(init=False, repr=False)
    _fid: int = field(init=False, repr=False)
    _F: Array = field(init=False, repr=False)
    _armature: Array = field(init=False, repr=False)
    _R_ref: Array = field(init=False, repr=False)
    _seed: Array = field(init=False, repr=False)
    _F_cs: tuple[Array, Array] = field(init=False, repr=False)
    _rows: tuple[int, ...] | None = field(init=False, repr=False)
    _row_array: Rows | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "coordinates", normalized(self.coordinates))
        rows = pose_rows(self.coordinates)
        model = dyn.load_chain(resolve_urdf(self.urdf), self.lock_joints, self.urdf)
        check_joint_count(model.nv, self.coordinates,
                          [model.names[i] for i in range(1, model.njoints)], self.urdf)
        if not model.existFrame(self.frame):
            raise ValueError(f"frame: no frame {self.frame!r} in {self.urdf}")
        g = np.asarray(self.base_gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError("base_gravity: expected 3 finite numbers")
        model.gravity.linear = g
        n = model.nv
        seed = pin.neutral(model) if self.q_seed is None else np.asarray(self.q_seed, float)
        if seed.shape != (n,) or not np.all(np.isfinite(seed)):
            raise ValueError(f"q_seed: expected {n} finite numbers")
        ref = np.asarray(self.orientation_reference, dtype=float)
        if ref.shape != (3,) or not np.all(np.isfinite(ref)):
            raise ValueError("orientation_reference: expected 3 finite ZYX angles")
        try:
            fid = model.getFrameId(self.frame)
        except ValueError:  # a joint and a body share the name: take the body
            fid = model.getFrameId(self.frame, pin.FrameType.BODY)
        dyn.scale_masses(model, self.mass_scale)
        dyn.add_payload(model, fid, self.payload_mass, self.payload_com, self.payload_inertia)
        F_cs = dyn.friction_levels(self.coulomb, self.stribeck, self.stribeck_velocity,
                                   self.friction_smoothing, n)
        derived: dict[str, Any] = {
            "_model": model, "_data": model.createData(), "_fid": fid,
            "_F": np.diag(dyn.per_joint(self.joint_friction, n, "joint_friction")),
            "_armature": dyn.per_joint(self.armature, n, "armature"),
            "_R_ref": matrix_from_zyx(ref), "_seed": seed, "_F_cs": F_cs, "_rows": rows,
            "_row_array": None if rows is None else np.array(rows, dtype=np.int64),
        }
        for name, value in derived.items():
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self._model.nv)

    @property
    def m(self) -> int:
        """Number of operational coordinates (``<= n``)."""
        return coordinate_dim(self.coordinates)

    @property
    def model(self) -> Any:
        """The (reduced) Pinocchio model, constant."""
        return self._model

    # -- kinematics -------------------------------------------------------------
    def _placement(self, q: Array) -> Any:
        pin.framesForwardKinematics(self._model, self._data, q)
        return self._data.oMf[self._fid]

    def _coords(self, M: Any) -> Array:
        p, R = M.translation, M.rotation
        rows = self.coordinate_rows
        if rows is not None:  # rows of the pose
            return coordinates_of(M.homogeneous, self._R_ref, rows)
        if self.coordinates == "planar-xy":
            return p[:2].copy()
        return np.array([p[0], p[1], math.atan2(R[1, 0], R[0, 0])])

    def fk(self, q: Array) -> Array:
        """Operational coordinates of the frame, Eq. (5)."""
        return self._coords(self._placement(q))

    def link_points(self, q: Array) -> Array:
        """Base origin, joint origins ``data.oMi[1:]`` and the frame origin, shape ``(k, 3)``.

        Consecutive points closer than :data:`LINK_POINT_TOL` (joints whose origins
        coincide, such as a wrist) are given once; the last row is the frame origin,
        the position part of :meth:`fk`.
        """
        m, d = self._model, self._data
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        points = [np.zeros(3)]
        for placement in d.oMi[1:]:
            p = np.array(placement.translation, dtype=float)
            if np.linalg.norm(p - points[-1]) > LINK_POINT_TOL:
                points.append(p)
        tool = np.array(d.oMf[self._fid].translation, dtype=float)
        if len(points) > 1 and np.linalg.norm(tool - points[-1]) <= LINK_POINT_TOL:
            points[-1] = tool
        else:
            points.append(tool)
        return np.array(points)

    def _geometric(self, q: Array) -> Array:
        return pin.computeFrameJacobian(self._model, self._data, q, self._fid,
                                        pin.LOCAL_WORLD_ALIGNED)

    def jacobian(self, q: Array) -> Array:
        """Analytical Jacobian of :meth:`fk`, Eq. (2)."""
        J6 = self._geometric(q)
        if self.coordinates == "planar-xy":
            return J6[:2].copy()
        if self.coordinates == "planar-xyphi":
            return J6[[0, 1, 5]].copy()
        H = self._data.oMf[self._fid].homogeneous  # computeFrameJacobian placed the frame
        return coordinate_kinematics(H, J6, self._R_ref, self._pose_rows())[1]

    def jacobian_dot(self, q: Array, dq: Array) -> Array:
        """Time derivative of :meth:`jacobian` along ``dq``."""
        pin.computeJointJacobiansTimeVariation(self._model, self._data, q, dq)
        pin.updateFramePlacements(self._model, self._data)
        dJ6 = pin.getFrameJacobianTimeVariation(self._model, self._data, self._fid,
                                                pin.LOCAL_WORLD_ALIGNED)
        if self.coordinates == "planar-xy":
            return dJ6[:2].copy()
        if self.coordinates == "planar-xyphi":
            return dJ6[[0, 1, 5]].copy()
        J6 = self._geometric(q)
        H = self._data.oMf[self._fid].homogeneous
        return coordinate_terms(H, J6, dJ6, np.asarray(dq, dtype=float), self._R_ref,
                                self._pose_rows())[2]

    # -- dynamics ---------------------------------------------------------------
    def mass_matrix(self, q: Array) -> Array:
        """``crba`` plus the diagonal armature."""
        M = pin.crba(self._model, self._data, q).copy()
        M[np.diag_indices_from(M)] += self._armature
        return M

    def coriolis_matrix(self, q: Array, dq: Array) -> Array:
        """Pinocchio's Coriolis matrix (Christoffel-consistent)."""
        return pin.computeCoriolisMatrix(self._model, self._data, q, dq).copy()

    def gravity(self, q: Array) -> Array:
        """Generalized gravity."""
        return pin.computeGeneralizedGravity(self._model, self._data, q).copy()

    def friction_matrix(self, q: Array) -> Array:
        """Diagonal viscous friction from the scenario."""
        return self._F

    @property
    def frame_id(self) -> int:
        """Pinocchio's id of the end-effector frame (:attr:`frame`)."""
        return self._fid

    @property
    def friction_levels(self) -> tuple[Array, Array]:
        """``(F_c, F_s)``: the Coulomb and Stribeck levels of :meth:`friction_torque`."""
        return self._F_cs

    def friction_torque(self, dq: Array) -> Array:
        """Coulomb/Stribeck torque opposing ``dq`` (:func:`friction_vector`)."""
        return friction_vector(*self._F_cs, float(self.stribeck_velocity),
                               float(self.friction_smoothing), np.asarray(dq, dtype=float))

    def dynamic_parameters(self) -> Array:
        """Inertial parameters ``theta``, shape ``(10 n,)``, of :mod:`pinocchio_dynamics`."""
        return dyn.dynamic_parameters(self._model)

    def regressor(self, q: Array, dq: Array, v: Array, a: Array) -> tuple[Array, Array]:
        """``(Y, known)``, ``Y theta + known = M a + C(q, dq) v + F v + g`` (Christoffel C).

        ``Y`` (n, 10 n) is :func:`~armsync.models.pinocchio_dynamics.slotine_li_regressor`,
        ``known = armature * a + F v``.
        """
        Y = dyn.slotine_li_regressor(self._model, self._data, q, dq, v, a)
        return Y, self._armature * np.asarray(a, float) + self._F @ np.asarray(v, float)

    def singularity_measure(self, q: Array) -> float:
        """Smallest singular value of the Jacobian, and ``|cos beta|`` if angles are used.

        The geometric Jacobian for whole poses and planar arms; the rows of the
        analytical one for a subset of the pose (``min(m, n)`` singular values).
        """
        J6 = self._geometric(q)
        if self.coordinate_rows is not None:  # :func:`armsync.models.pose.coordinate_singularity`
            H = self._data.oMf[self._fid].homogeneous
            return float(coordinate_singularity(H, J6, self._R_ref, self.coordinate_rows))
        rows = [0, 1] if self.coordinates == "planar-xy" else [0, 1, 5]
        return float(np.linalg.svd(J6[rows], compute_uv=False)[-1])

    # -- fused evaluation for the compiled controller step -------------------------------
    def raw_placement_jacobian(self, q: Array) -> tuple[Array, Array]:
        """Frame placement (4x4) and geometric Jacobian (LOCAL_WORLD_ALIGNED), 2 calls."""
        J6 = pin.computeFrameJacobian(self._model, self._data, q, self._fid,
                                      pin.LOCAL_WORLD_ALIGNED)
        return self._data.oMf[self._fid].homogeneous, J6

    def raw_placement(self, q: Array) -> Array:
        """Frame placement (4x4) only."""
        pin.forwardKinematics(self._model, self._data, q)
        return pin.updateFramePlacement(self._model, self._data, self._fid).homogeneous

    def raw_terms(self, q: Array, dq: Array) -> tuple[Array, ...]:
        """``(H, J6, dJ6, M, C, g)`` from Pinocchio in the fewest calls (no armature in M).

        One pass of ``computeJointJacobiansTimeVariation`` gives the kinematics, the
        joint Jacobians and their time variation; ``crba``, ``computeCoriolisMatrix`` and
        ``computeGeneralizedGravity`` give the dynamics.
        """
        m, d, f = self._model, self._data, self._fid
        pin.computeJointJacobiansTimeVariation(m, d, q, dq)
        H = pin.updateFramePlacement(m, d, f).homogeneous
        J6 = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)
        dJ6 = pin.getFrameJacobianTimeVariation(m, d, f, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(m, d, q)
        C = pin.computeCoriolisMatrix(m, d, q, dq)
        g = pin.computeGeneralizedGravity(m, d, q)
        return H, J6, dJ6, M, C, g

    def terms(self, q: Array, dq: Array) -> tuple[Array, ...]:
        """``(x, J, dJ, M, C, F, g)`` in one Pinocchio pass (rows of the pose), else per term."""
        rows = self.coordinate_rows
        if rows is None:
            return (self.fk(q), self.jacobian(q), self.jacobian_dot(q, dq), self.mass_matrix(q),
                    self.coriolis_matrix(q, dq), self.friction_matrix(q), self.gravity(q))
        H, J6, dJ6, M, C, g = self.raw_terms(q, dq)
        x, J, dJ = coordinate_terms(np.asarray(H), np.asarray(J6), np.asarray(dJ6),
                                    np.asarray(dq, dtype=float), self._R_ref, rows)
        M = np.array(M)
        M[np.diag_indices_from(M)] += self._armature
        return x, J, dJ, M, np.array(C), self._F, np.array(g)

    @property
    def armature_vector(self) -> Array:
        """The diagonal armature added to ``crba``."""
        return self._armature

    @property
    def reference_rotation(self) -> Array:
        """``R_ref`` of the pose coordinates."""
        return self._R_ref

    def _pose_rows(self) -> Rows:
        rows = self._row_array
        assert rows is not None  # the planar choices were handled before
        return rows

    @property
    def coordinate_rows(self) -> Rows | None:
        """The rows of the pose the coordinates are (an int array), ``None`` for planar."""
        return self._row_array

    # -- inverse kinematics ------------------------------------------------------
    def inverse_kinematics(self, x: Array, q0: Array | None = None) -> Array:  # noqa: D417
        """Newton's method on the analytical Jacobian from ``q0`` (default ``q_seed``).

        A redundant arm (``m < n``) takes the least-norm Newton step: the solution near
        the seed.

        Raises
        ------
        ValueError
            If it does not converge (unreachable or singular target).
        """
        x = np.asarray(x, dtype=float)
        q = (self._seed if q0 is None else np.asarray(q0, dtype=float)).copy()
        for _ in range(IK_ITERATIONS):
            err = x - self.fk(q)
            if np.max(np.abs(err)) < IK_TOL:
                return q
            J = self.jacobian(q)
            try:
                step = (np.linalg.solve(J, err) if J.shape[0] == J.shape[1]
                        else np.linalg.lstsq(J, err, rcond=None)[0])
            except np.linalg.LinAlgError:
                break
            norm = np.max(np.abs(step))
            q = q + (step if norm <= IK_MAX_STEP else step * (IK_MAX_STEP / norm))
        raise ValueError(f"position {x.tolist()} not reached by {self.urdf}:{self.frame} "
                         "from the seed (outside the workspace, or singular)")

    def reaches(self, x: Array) -> bool:
        """Whether :meth:`inverse_kinematics` converges for ``x``."""
        try:
            self.inverse_kinematics(x)
        except ValueError:
            return False
        return True
