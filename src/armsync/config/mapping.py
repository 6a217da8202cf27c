"""The ``[mapping]`` table: the leader's operational space onto the follower's.

Positions map as ``p = diag(scale) R p_m + offset`` (``offset`` in m, in the follower's
base frame); ``R`` is the rotation of the leader's frame in the follower's, given as ZYX
Euler angles ``rotation = [yaw, pitch, roll]`` [rad]. Orientation coordinates (relative
to each arm's ``orientation_reference``) are composed as ``R E(phi_m)``; for a rotation
about ``z`` that is the yaw angle plus ``yaw`` (constant: the rates are unchanged). With
orientation coordinates a pitch or roll is refused (it would make the Euler-angle map
non-linear); position-only coordinates (``"position"``) take any rotation. ``rotation`` may
also be the matrix ``R`` itself: 2x2 for planar coordinates, 3x3 for spatial ones.

``default`` fills the keys the table leaves out: ``"identity"`` (scale 1, offset 0) or
``"reach"`` (scale = follower reach / leader reach, offset = follower home -
scale R leader home, the homes being ``initial.x`` and ``initial.x_m``). The reach of an
arm is the length of its polyline of joint origins (:meth:`link_points`): ``a1 + a2``
for a two-link arm, an upper bound for a URDF arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from armsync.models.base import ArmModel, Array, coordinate_count, coordinate_groups
from armsync.models.coordinates import components
from armsync.models.mapping import map_record, map_series
from armsync.models.planar2 import Planar2
from armsync.models.pose import matrix_from_zyx, zyx_from_matrix

#: Values of ``mapping.default``.
MAPPING_DEFAULTS = ("identity", "reach")
#: Tolerance on ``R^T R = I`` and ``det R = 1`` of a ``mapping.rotation`` matrix.
ROTATION_TOL = 1e-6


def _numbers(value: object, name: str) -> Array:
    """A number or a list of finite numbers as a 1-D array; ``ValueError`` naming ``name``."""
    if isinstance(value, bool):
        raise ValueError(f"{name}: expected a number or a list of numbers, got {value!r}")
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number or a list of numbers, got {value!r}") \
            from None
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite numbers, got {value!r}")
    return arr


@dataclass(frozen=True)
class WorkspaceMap:
    """The ``[mapping]`` table as written (checked; resolved by :func:`resolve_map`).

    Parameters
    ----------
    scale : float or list of float, optional
        One factor, or one per position axis (> 0). Default: from ``default``.
    offset : list of float, optional
        Position offset [m] in the follower's base frame. Default: from ``default``.
    rotation : float, list of float or matrix
        ``[yaw, pitch, roll]`` [rad] of the leader's frame in the follower's (a number:
        the yaw), or its rotation matrix (2x2 planar, 3x3 spatial: :func:`rotation_angles`).
        With orientation coordinates only ``pitch = roll = 0`` is supported.
    default : {"identity", "reach"}
        What fills ``scale`` and ``offset`` when they are not given.
    """

    scale: float | tuple[float, ...] | None = None
    offset: tuple[float, ...] | None = None
    rotation: float | tuple[float, ...] | tuple[tuple[float, ...], ...] = (0.0, 0.0, 0.0)
    default: str = "identity"

    def __post_init__(self) -> None:
        if self.default not in MAPPING_DEFAULTS:
            raise ValueError(f"mapping.default: expected one of {', '.join(MAPPING_DEFAULTS)}, "
                             f"got {self.default!r}")
        if self.scale is not None:
            s = _numbers(self.scale, "mapping.scale")
            if np.any(s <= 0.0):
                raise ValueError(f"mapping.scale: must be > 0, got {self.scale!r}")
            object.__setattr__(self, "scale", float(s[0]) if np.ndim(self.scale) == 0
                               else tuple(map(float, s)))
        if self.offset is not None:
            object.__setattr__(self, "offset",
                               tuple(map(float, _numbers(self.offset, "mapping.offset"))))
        if np.ndim(self.rotation) == 2:  # a matrix: checked against the arms (resolve_map)
            try:
                mat = np.asarray(self.rotation, dtype=float)
            except (TypeError, ValueError):
                mat = np.array([np.nan])
            if not np.all(np.isfinite(mat)):
                raise ValueError(f"mapping.rotation: expected finite numbers, got "
                                 f"{self.rotation!r}")
            object.__setattr__(self, "rotation", tuple(tuple(map(float, r)) for r in mat))
            return
        rot = _numbers(self.rotation, "mapping.rotation")
        if rot.size == 1:
            rot = np.array([rot[0], 0.0, 0.0])
        if rot.size != 3:
            raise ValueError(f"mapping.rotation: expected [yaw, pitch, roll] (3 numbers) or "
                             f"one yaw, got {rot.size}")
        object.__setattr__(self, "rotation", tuple(map(float, rot)))


@dataclass(frozen=True, eq=False)
class ResolvedMap:
    """The map of a scenario: ``y = A x + o`` (:mod:`armsync.models.mapping`)."""

    A: Array
    o: Array
    identity: bool
    scale: tuple[float, ...]
    offset: tuple[float, ...]
    yaw: float

    def apply(self, x: Array) -> Array:
        """The mapped point ``A x + o`` (for checks before a run): :func:`map_series`."""
        X = np.atleast_2d(np.asarray(x, dtype=float))
        return map_series(self.record(), X, X)[0].reshape(np.shape(x))

    def apply_rows(self, X: Array) -> Array:
        """``A x + o`` of each row of ``X`` (:func:`map_series`)."""
        X = np.asarray(X, dtype=float)
        return map_series(self.record(), X, X)[0]

    def record(self) -> np.ndarray:
        """The map as the parameter record element the laws read (:func:`map_record`)."""
        return map_record(self.A, self.o, not self.identity)[0]


def rotation_angles(rotation: Any, d: int) -> tuple[float, float, float]:
    """``(yaw, pitch, roll)`` [rad] of a checked ``mapping.rotation`` for ``d`` position axes.

    Angles are returned as they are; a matrix must be ``d x d`` and a rotation
    (``R^T R = I``, ``det R = 1``, to :data:`ROTATION_TOL`): a 2x2 one gives its yaw, a 3x3
    one its ZYX angles (:func:`armsync.models.pose.zyx_from_matrix`).

    Raises
    ------
    ValueError
        Naming ``mapping.rotation``, the expected and the given shape.
    """
    if np.ndim(rotation) != 2:
        yaw, pitch, roll = rotation
        return float(yaw), float(pitch), float(roll)
    R = np.asarray(rotation, dtype=float)
    if R.shape != (d, d):
        kind = "planar" if d == 2 else "spatial"
        raise ValueError(f"mapping.rotation: expected one yaw, [yaw, pitch, roll] [rad] or a "
                         f"{d}x{d} rotation matrix for {kind} coordinates, got shape {R.shape}")
    if np.max(np.abs(R.T @ R - np.eye(d))) > ROTATION_TOL or \
            abs(float(np.linalg.det(R)) - 1.0) > ROTATION_TOL:
        raise ValueError(f"mapping.rotation: {R.tolist()} is not a rotation matrix (R^T R = I "
                         f"and det R = 1, to {ROTATION_TOL:g})")
    if d == 2:
        return math.atan2(R[1, 0], R[0, 0]), 0.0, 0.0
    yaw, pitch, roll = (float(v) for v in zyx_from_matrix(R))
    return (yaw, *(0.0 if abs(v) < ROTATION_TOL else v for v in (pitch, roll)))  # type: ignore[return-value]


def yaw_of(rotation: Any) -> float:
    """The yaw [rad] of a ``mapping.rotation`` value as written.

    A number, the first of a list, ``atan2(R10, R00)`` of a matrix; 0 for anything else
    (the value is checked by :class:`WorkspaceMap`).
    """
    try:
        arr = np.asarray(rotation, dtype=float)
    except (TypeError, ValueError):
        return 0.0
    if arr.ndim == 2 and arr.shape[0] >= 2 and arr.shape[1] >= 1:
        value = math.atan2(arr[1, 0], arr[0, 0])
    else:
        value = float(arr.flat[0]) if arr.ndim <= 1 and arr.size else 0.0
    return value if math.isfinite(value) else 0.0


def reach(arm: ArmModel) -> float:
    """Length of the arm's polyline of joint origins and tool point at ``q = 0`` [m].

    Consecutive joint origins of revolute joints keep their distance, so this is the
    same at every ``q``: ``a1 + a2`` for a two-link arm, an upper bound of the tool's
    distance from the first joint for a URDF arm.
    """
    pts = arm.link_points(np.zeros(arm.n))
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def resolve_map(sc: Any) -> ResolvedMap:
    """The :class:`ResolvedMap` of the scenario ``sc`` being built (``ValueError``: field)."""
    table: WorkspaceMap = sc.mapping
    if not isinstance(table, WorkspaceMap):
        raise ValueError("mapping: expected a table")
    n = coordinate_count(sc.leader)
    groups = coordinate_groups(sc.leader)
    if [(g, p) for g, p, _ in groups] != [(g, p) for g, p, _ in coordinate_groups(sc.follower)]:
        raise ValueError("mapping: leader and follower have different operational coordinates")
    coords = getattr(sc.leader, "coordinates", "planar-xy")
    names = components(coords) if coords not in ("planar-xy", "planar-xyphi") else ("x", "y")
    if groups[0][0] != "position" or tuple(names[:groups[0][1].stop]) not in (
            ("x", "y"), ("x", "y", "z")):  # no x, y (, z) positions to scale and rotate
        if table.scale is None and table.offset is None and not np.any(table.rotation) \
                and table.default == "identity":
            eye = np.eye(n)
            eye.setflags(write=False)
            return ResolvedMap(eye, np.zeros(n), True, (), (), 0.0)
        raise ValueError(f"mapping: scales and rotates the positions x, y (and z); the "
                         f"coordinates {list(names)} do not have them")
    pos = groups[0][1]
    d = pos.stop - pos.start
    yaw, pitch, roll = rotation_angles(table.rotation, d)
    if len(groups) > 1 and (pitch != 0.0 or roll != 0.0):
        raise ValueError("mapping.rotation: with orientation coordinates only a rotation "
                         "about z (yaw) is supported; pitch and roll must be 0 (a general "
                         "rotation would make the map of the ZYX angles non-linear). "
                         "Position-only coordinates take any rotation")
    if d == 3:
        R = matrix_from_zyx(np.array([yaw, pitch, roll]))
    elif pitch != 0.0 or roll != 0.0:
        raise ValueError("mapping.rotation: planar positions turn about z only (yaw)")
    else:
        c, s_ = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s_], [s_, c]])
    if table.scale is not None:
        scale = np.broadcast_to(np.atleast_1d(table.scale), (d,)) if np.ndim(table.scale) == 0 \
            else np.asarray(table.scale)
        if scale.size != d:
            raise ValueError(f"mapping.scale: expected 1 or {d} numbers (the position axes), "
                             f"got {scale.size}")
    elif table.default == "reach":
        scale = np.full(d, reach(sc.follower) / reach(sc.leader))
    else:
        scale = np.ones(d)
    SR = np.diag(scale) @ R
    if table.offset is not None:
        offset = np.asarray(table.offset)
        if offset.size != d:
            raise ValueError(f"mapping.offset: expected {d} numbers (the position axes), "
                             f"got {offset.size}")
    elif table.default == "reach":
        offset = np.asarray(sc.initial.x)[pos] - SR @ np.asarray(sc.initial.x_m)[pos]
    else:
        offset = np.zeros(d)
    A, o = np.eye(n), np.zeros(n)
    A[pos, pos], o[pos] = SR, offset
    if len(groups) > 1 and yaw != 0.0:  # the yaw angle of pose-zyx / the phi of planar-xyphi
        names = components(getattr(sc.leader, "coordinates", "planar-xyphi"))
        if names[groups[1][1].start] not in ("yaw", "phi"):
            raise ValueError(f"mapping.rotation: a yaw needs the yaw among the coordinates "
                             f"(the orientation coordinates are {list(names[d:])})")
        o[groups[1][1].start] = yaw
    identity = bool(np.array_equal(A, np.eye(n)) and not np.any(o))
    for arr in (A, o):
        arr.setflags(write=False)
    return ResolvedMap(A, o, identity, tuple(map(float, scale)), tuple(map(float, offset)),
                       yaw)


def outside_workspace(arm: ArmModel, points: Array) -> int | None:
    """The first row of ``points`` (operational coordinates) outside ``arm``'s workspace.

    Exact for a two-link arm (its annulus, :meth:`Planar2.reaches`); for other arms a
    point whose position is farther from the base than :func:`reach` (an upper bound of
    the tool's distance) is outside (the inverse kinematics of every point would cost
    milliseconds each). ``None``: all inside.
    """
    if isinstance(arm, Planar2):
        inside = np.array([arm.reaches(p) for p in points], dtype=bool)
    else:
        pos = coordinate_groups(arm)[0][1]
        inside = np.linalg.norm(np.asarray(points)[:, pos], axis=1) <= reach(arm)
    out = np.flatnonzero(~inside)
    return int(out[0]) if out.size else None


def check_mapped_recording(sc: Any) -> None:
    """Refuse a map that puts a recorded leader outside the follower's workspace.

    The follower tracks ``A x_m + o`` (:class:`ResolvedMap`); a sample mapped outside its
    workspace drives it stretched out against its boundary, through its singularities.
    Every valid sample of the recording is checked before the run (a simulated leader's
    path is checked point by point by :class:`armsync.config.Scenario`).

    Raises
    ------
    ValueError
        Naming ``mapping.offset``, the first sample's time and the mapped point.
    """
    rec = sc.recording
    if rec is None:
        return
    data = rec.data
    good = np.flatnonzero(np.all(np.isfinite(data.q), axis=1))
    x_m = np.array([sc.leader.fk(q) for q in data.q[good]])
    mapped = sc.workspace_map.apply_rows(x_m)
    k = outside_workspace(sc.follower, mapped)
    if k is None:
        return
    i, m = int(good[k]), sc.workspace_map
    raise ValueError(
        f"mapping.offset: the mapped leader A x_m + o at t = {data.t[i]:g} s "
        f"({data.source}: {data.where(i + 1)}) is "
        f"[{', '.join(f'{v:.4g}' for v in mapped[k])}], outside the follower arm's workspace "
        f"(mapping scale [{', '.join(f'{v:.4g}' for v in m.scale)}], offset "
        f"[{', '.join(f'{v:.4g}' for v in m.offset)}] m); choose mapping.offset (and "
        "mapping.scale) so that the mapped recording stays in the follower's reach")
