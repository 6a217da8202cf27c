"""Which compiled loop runs a scenario's arms, and the arms as that loop's arrays.

Two arm families are compiled end to end: two-link arms (:mod:`armsync.fast.planar2`,
closed-form terms) and URDF arms in rows of the pose (:mod:`armsync.fast.urdf`, the
rigid-body algorithms of :mod:`armsync.models.chain`). Both modules have the same entry
points with the same arguments; the engines and the controller ask this module for one
and never name a family. The Python-driven backends' loops (:func:`python_loop`,
:func:`python_realistic`) are chosen here too.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from armsync.config.scenario import Scenario
from armsync.loop.compose import NUMPY_LOOP, Loop, make_loop
from armsync.loop.realistic import Realistic, make_realistic
from armsync.models.base import (
    arm_dynamics,
    arm_joint_dynamics,
    arm_kinematics,
    arm_singularity,
)
from armsync.models.planar2 import Planar2
from armsync.records import size_free


def compiled_module(sc: Scenario) -> ModuleType:
    """The compiled loop of the arms of ``sc`` (backend ``"numba"``)."""
    if isinstance(sc.follower, Planar2):
        from armsync.fast import planar2

        return planar2
    from armsync.fast import urdf

    return urdf


def compiled_arm(model: Any, sc: Scenario) -> Any:
    """``model`` as the compiled loop takes it: coefficients, or :class:`UrdfArrays`."""
    if isinstance(model, Planar2):
        # writable: numba types a read-only array apart, and every kernel would compile again
        # for a model whose coefficients arrive read-only (seen in the comparison's runs)
        return np.require(model.coeffs, dtype=float, requirements=["C", "W"])
    from armsync.models.urdf_terms import urdf_arrays

    return urdf_arrays(model, sc.simulation.singular_threshold)


def compiled_records(sc: Scenario, records: np.ndarray) -> np.ndarray:
    """A one-element record array as the compiled loop of the arms of ``sc`` reads it.

    URDF arms: size-free (:func:`armsync.records.size_free`, a view), so one compile of
    each kernel serves every pair of arm sizes. Two-link arms: as it is (the sized record,
    whose static shapes the closed-form terms unroll).
    """
    return records if isinstance(sc.follower, Planar2) else size_free(records)


def python_loop(backend: str) -> Loop:
    """The Python-driven loop of a backend: the numpy loop, or the fused 6-DOF one.

    Not ``"fused"``: :data:`~armsync.loop.compose.NUMPY_LOOP`. ``"fused"``: Pinocchio's
    terms in the fewest calls with compiled pose coordinates (:mod:`armsync.fast.pose`),
    and the fused controller sample.
    """
    if backend != "fused":
        return NUMPY_LOOP
    from armsync.fast import pose  # compiles the fused step: only when it is asked for

    return make_loop(pose.kinematics, pose.dynamics, arm_joint_dynamics, arm_singularity,
                     pose.controller_step)


def python_realistic(backend: str) -> Realistic:
    """The realistic loop of the Python-driven backends (model objects as the arms)."""
    return make_realistic(python_loop(backend), arm_kinematics, arm_dynamics, arm_singularity)
