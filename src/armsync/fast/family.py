"""Which compiled loop runs a scenario's arms, and the arms as that loop's arrays.

Two arm families are compiled end to end: two-link arms (:mod:`armsync.fast.planar2`,
closed-form terms) and URDF arms in rows of the pose (:mod:`armsync.fast.urdf`, the
rigid-body algorithms of :mod:`armsync.models.chain`). Both modules have the same entry
points with the same arguments; the engines and the controller ask this module for one
and never name a family.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from armsync.config import Scenario
from armsync.models.planar2 import Planar2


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
        return model.coeffs
    from armsync.models.urdf_terms import urdf_arrays

    return urdf_arrays(model, sc.simulation.singular_threshold)
