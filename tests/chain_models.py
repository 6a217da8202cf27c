"""Models for the tests of the compiled rigid-body algorithms (chain, ABA, regressor).

The built-in scenarios' arms, a scaled UR5 with a payload, and a hand-built tree with every
joint kind :func:`armsync.models.chain.chain_of` takes (unaligned revolute and prismatic,
RX, PY, RZ), random placements and inertias, armature and an oblique gravity.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pinocchio as pin

from armsync.config.files import load_scenario
from armsync.models.pinocchio_arm import PinocchioArm


@functools.cache
def scenario_arm(name: str, side: str) -> PinocchioArm:
    """The ``side`` (``"leader"``, ``"follower"``) arm of the built-in scenario ``name``."""
    arm = getattr(load_scenario(name), side)
    assert isinstance(arm, PinocchioArm)
    return arm


@functools.cache
def loaded_arm() -> PinocchioArm:
    """A UR5 with every inertia scaled by 1.3 and a 2 kg payload on its tool."""
    return PinocchioArm(urdf="ur5", frame="tool0", mass_scale=1.3, payload_mass=2.0,
                        payload_com=(0.0, 0.0, 0.05), payload_inertia=(0.01, 0.01, 0.02))


def placement(rng: np.random.Generator, scale: float = 0.3) -> Any:
    """A random placement: any rotation, a translation of about ``scale`` [m]."""
    return pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3)),
                   rng.normal(0.0, scale, 3))


def inertia(rng: np.random.Generator) -> Any:
    """A random body: 0.5-3 kg, a centre of mass near the joint, a positive inertia."""
    A = rng.normal(0.0, 0.2, (3, 3))
    return pin.Inertia(float(rng.uniform(0.5, 3.0)), rng.normal(0.0, 0.1, 3),
                       A @ A.T + 0.01 * np.eye(3))


def unit(v: list[float]) -> np.ndarray:
    """``v`` normalized."""
    a = np.array(v, dtype=float)
    return a / np.linalg.norm(a)


@functools.cache
def tree_model(seed: int, armature_hi: float) -> Any:
    """A tree: 1 RevoluteUnaligned -> 2 PrismaticUnaligned -> 3 RX -> 4 PY, and
    1 -> 5 RZ -> 6 RevoluteUnaligned; armature in [0.01, ``armature_hi``], oblique gravity,
    operational frames ``tool6`` and ``tool4``."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    model.gravity.linear = np.array([0.4, -1.3, -9.6])
    joints = [(0, pin.JointModelRevoluteUnaligned(unit([1.0, -2.0, 0.5])), "ru1"),
              (1, pin.JointModelPrismaticUnaligned(unit([0.3, 0.4, -1.0])), "pu2"),
              (2, pin.JointModelRX(), "rx3"),
              (3, pin.JointModelPY(), "py4"),
              (1, pin.JointModelRZ(), "rz5"),
              (5, pin.JointModelRevoluteUnaligned(unit([-0.2, 1.0, 0.7])), "ru6")]
    for parent, joint, name in joints:
        jid = model.addJoint(parent, joint, placement(rng), name)
        model.appendBodyToJoint(jid, inertia(rng), pin.SE3.Identity())
    model.armature = rng.uniform(0.01, armature_hi, model.nv)
    model.addFrame(pin.Frame("tool6", 6, placement(rng), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("tool4", 4, placement(rng), pin.FrameType.OP_FRAME))
    return model
