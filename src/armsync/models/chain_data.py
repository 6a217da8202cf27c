"""A Pinocchio model's kinematic tree and inertias as arrays: :class:`Chain`, :func:`chain_of`.

What :mod:`armsync.models.chain`'s compiled rigid-body algorithms read, copied once out of a
``pinocchio.Model`` (fixed base, revolute and prismatic joints, a tree in Pinocchio's
depth-first order). Joints are numbered from 0 (Pinocchio's joint ``k + 1``); the base's
parent is -1.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from armsync.models.base import Array

__all__ = ["AXIS_TOL", "PRISMATIC_JOINTS", "REVOLUTE_JOINTS", "Chain", "IntArray", "chain_of"]

IntArray = NDArray[np.int64]

#: Pinocchio joint models read by :func:`chain_of`, with their fixed axis (``None``: the
#: model's ``axis``).
REVOLUTE_JOINTS: dict[str, tuple[float, float, float] | None] = {
    "JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0), "JointModelRevoluteUnaligned": None}
PRISMATIC_JOINTS: dict[str, tuple[float, float, float] | None] = {
    "JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0),
    "JointModelPZ": (0.0, 0.0, 1.0), "JointModelPrismaticUnaligned": None}
#: Largest ``| |axis| - 1 |`` accepted.
AXIS_TOL = 1e-12


class Chain(NamedTuple):
    """A fixed-base tree of revolute/prismatic joints, from :func:`chain_of`.

    Joint ``k`` (0-based) is Pinocchio's joint ``k + 1`` (joint 0, the universe, is not
    stored); its velocity index is ``k``. ``nj`` joints.

    Attributes
    ----------
    parent : (nj,) int64
        Parent joint, ``-1`` for the base; ``parent[k] < k``.
    rotation, translation : (nj, 3, 3), (nj, 3)
        ``model.jointPlacements``: the joint frame in the parent joint's frame.
    axis : (nj, 3)
        Unit axis in the joint frame.
    kind : (nj,) int64
        0 revolute, 1 prismatic.
    idx_v : (nj,) int64
        Pinocchio's ``idx_v`` (``= k``: one velocity per joint).
    mass, com, inertia : (nj,), (nj, 3), (nj, 3, 3)
        Body of each joint: mass, centre of mass in the joint frame, rotational inertia
        about the centre of mass (``model.inertias``).
    armature : (nj,)
        ``model.armature`` (on the diagonal of ``crba``, and ``armature * ddq`` in ``rnea``).
    subtree_end : (nj,) int64
        The subtree of ``k`` is the joints ``k .. subtree_end[k] - 1``.
    support : (nj,) int64
        1 for the joints that move the frame (``model.supports`` of its joint), else 0.
    frame_joint : (1,) int64
        The frame's parent joint (``-1``: the frame is on the base).
    frame_rotation, frame_translation : (3, 3), (3,)
        The frame's placement in its joint's frame.
    gravity : (3,)
        ``model.gravity.linear`` [m/s^2].
    """

    parent: IntArray
    rotation: Array
    translation: Array
    axis: Array
    kind: IntArray
    idx_v: IntArray
    mass: Array
    com: Array
    inertia: Array
    armature: Array
    subtree_end: IntArray
    support: IntArray
    frame_joint: IntArray
    frame_rotation: Array
    frame_translation: Array
    gravity: Array


def _joint_axis(joint: Any, name: str) -> tuple[int, Array]:
    """``(kind, unit axis)`` of one Pinocchio joint, or a ValueError naming it."""
    short = joint.shortname()
    if short in REVOLUTE_JOINTS:
        kind, fixed = 0, REVOLUTE_JOINTS[short]
    elif short in PRISMATIC_JOINTS:
        kind, fixed = 1, PRISMATIC_JOINTS[short]
    else:
        raise ValueError(
            f"chain_of: joint {name!r} is a {short} (nq={joint.nq}, nv={joint.nv}); only "
            "revolute and prismatic joints are supported (RX/RY/RZ, RevoluteUnaligned, "
            "PX/PY/PZ, PrismaticUnaligned)")
    if joint.nq != 1 or joint.nv != 1:
        raise ValueError(f"chain_of: joint {name!r} has nq={joint.nq}, nv={joint.nv}; "
                         "expected 1 and 1")
    axis = np.array(fixed if fixed is not None else joint.extract().axis, dtype=float)
    if axis.shape != (3,) or abs(float(np.linalg.norm(axis)) - 1.0) > AXIS_TOL:
        raise ValueError(f"chain_of: joint {name!r} has the axis {axis.tolist()}, "
                         "not a unit vector")
    return kind, axis


def chain_of(model: Any, frame_id: int) -> Chain:
    """The :class:`Chain` of a Pinocchio model and its end-effector frame ``frame_id``.

    Raises
    ------
    ValueError
        For a joint that is not revolute or prismatic (free flyer, spherical, planar,
        composite, mimic, continuous with ``nq != nv``, ...), naming it; for joints not in
        depth-first order, an unknown frame or gravity with an angular part.
    """
    nj = int(model.njoints) - 1
    parent = np.empty(nj, dtype=np.int64)
    rotation = np.empty((nj, 3, 3))
    translation = np.empty((nj, 3))
    axis = np.empty((nj, 3))
    kind = np.empty(nj, dtype=np.int64)
    idx_v = np.empty(nj, dtype=np.int64)
    mass = np.empty(nj)
    com = np.empty((nj, 3))
    inertia = np.empty((nj, 3, 3))
    for k in range(nj):
        i = k + 1
        name = str(model.names[i])
        kind[k], axis[k] = _joint_axis(model.joints[i], name)
        parent[k] = int(model.parents[i]) - 1
        if parent[k] >= k:
            raise ValueError(f"chain_of: joint {name!r} comes before its parent")
        idx_v[k] = int(model.joints[i].idx_v)
        if idx_v[k] != k:
            raise ValueError(f"chain_of: joint {name!r} has idx_v={idx_v[k]}, expected {k}")
        placement = model.jointPlacements[i]
        rotation[k] = placement.rotation
        translation[k] = placement.translation
        body = model.inertias[i]
        mass[k] = float(body.mass)
        com[k] = body.lever
        inertia[k] = body.inertia
    subtree_end = np.arange(1, nj + 1, dtype=np.int64)
    for k in range(nj - 1, -1, -1):
        if parent[k] >= 0:
            subtree_end[parent[k]] = max(subtree_end[parent[k]], subtree_end[k])
    for k in range(nj):  # depth-first: every joint of k .. subtree_end - 1 descends from k
        for j in range(k + 1, int(subtree_end[k])):
            if parent[j] < k:
                raise ValueError(f"chain_of: joints are not in depth-first order (joint "
                                 f"{str(model.names[j + 1])!r} inside the subtree of "
                                 f"{str(model.names[k + 1])!r})")
    if not 0 <= int(frame_id) < len(model.frames):
        raise ValueError(f"chain_of: no frame {frame_id} (the model has {len(model.frames)})")
    frame = model.frames[int(frame_id)]
    joint = int(frame.parentJoint) - 1
    support = np.zeros(nj, dtype=np.int64)
    j = joint
    while j >= 0:
        support[j] = 1
        j = int(parent[j])
    g = model.gravity
    if np.any(np.asarray(g.angular) != 0.0):
        raise ValueError("chain_of: model.gravity has an angular part; expected only linear")
    armature = np.array(model.armature, dtype=float).reshape(-1)
    if armature.shape != (nj,):
        raise ValueError(f"chain_of: model.armature has {armature.size} entries, expected {nj}")
    c = np.ascontiguousarray
    return Chain(
        parent=parent, rotation=rotation, translation=translation, axis=axis, kind=kind,
        idx_v=idx_v, mass=mass, com=com, inertia=inertia, armature=c(armature),
        subtree_end=subtree_end, support=support,
        frame_joint=np.array([joint], dtype=np.int64),
        frame_rotation=c(np.array(frame.placement.rotation, dtype=float)),
        frame_translation=c(np.array(frame.placement.translation, dtype=float)),
        gravity=c(np.array(g.linear, dtype=float)))
