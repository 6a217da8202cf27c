"""The one place where an implementation (backend) is chosen for a scenario."""

from __future__ import annotations

from typing import Literal

from armsync.config import Scenario
from armsync.errors import InputError

Backend = Literal["auto", "numba", "fused", "numpy"]


def _pose_pair(sc: Scenario) -> bool:
    """6-DOF pose-zyx URDF arms and a law the fused step has (not the adaptive one)."""
    arms = (sc.leader, sc.follower)
    return sc.follower_control.law != "adaptive" and all(
        type(a).__name__ == "PinocchioArm" and getattr(a, "coordinates", "") == "pose-zyx"
        and a.n == 6 for a in arms)  # n = m = 6: not a redundant arm


def resolve_backend(sc: Scenario, backend: Backend) -> Literal["numba", "fused", "numpy"]:
    """The implementation a scenario gets (the only place a backend is chosen).

    ``"auto"``: ``"numba"`` (everything compiled) for two-link scenarios, ``"fused"``
    (fewest Pinocchio calls + one compiled call for the laws) for 6-DOF ``pose-zyx``
    URDF pairs, ``"numpy"`` otherwise (numba is a core dependency). Every backend runs the same
    functions of :mod:`armsync.control`, compiled or not.
    """
    from armsync.models.planar2 import Planar2

    two_link = isinstance(sc.leader, Planar2) and isinstance(sc.follower, Planar2)
    if backend == "numba" and not two_link:
        raise InputError("simulation.backend: 'numba' covers two-link (Planar2) arms only")
    if backend == "fused" and not _pose_pair(sc):
        raise InputError("simulation.backend: 'fused' covers 6-DOF pose-zyx URDF arms only")
    if backend == "numpy":
        return "numpy"
    if two_link:
        return "numba"
    return "fused" if _pose_pair(sc) else "numpy"
