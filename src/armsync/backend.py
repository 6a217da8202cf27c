"""The one place where an implementation (backend) is chosen for a scenario."""

from __future__ import annotations

from typing import Literal

from armsync.config import Scenario
from armsync.errors import InputError

Backend = Literal["auto", "numba", "fused", "numpy"]


def _pose_pair(sc: Scenario) -> bool:
    """URDF arms in rows of the pose (any n >= m) and a law the fused step has.

    Not the adaptive law (its regressor is Pinocchio's, called between the laws), not the
    planar coordinate choices of URDF arms.
    """
    arms = (sc.leader, sc.follower)
    return sc.follower_control.law != "adaptive" and all(
        type(a).__name__ == "PinocchioArm" and getattr(a, "coordinate_rows", None) is not None
        for a in arms)


def resolve_backend(sc: Scenario, backend: Backend) -> Literal["numba", "fused", "numpy"]:
    """The implementation a scenario gets (the only place a backend is chosen).

    ``"auto"``: ``"numba"`` (everything compiled) for two-link scenarios, ``"fused"``
    (fewest Pinocchio calls + one compiled call for the laws) for URDF pairs in rows of
    the pose (``pose-zyx``, ``position``, ``position-yaw``, component lists; any ``n >= m``,
    redundant arms included) with a law other than the adaptive one, ``"numpy"``
    otherwise (numba is a core dependency). Every backend runs the same
    functions of :mod:`armsync.control`, compiled or not.
    """
    from armsync.models.planar2 import Planar2

    two_link = isinstance(sc.leader, Planar2) and isinstance(sc.follower, Planar2)
    if backend == "numba" and not two_link:
        raise InputError("simulation.backend: 'numba' covers two-link (Planar2) arms only")
    if backend == "fused" and not _pose_pair(sc):
        raise InputError("simulation.backend: 'fused' covers URDF arms in rows of the pose "
                         "(not planar coordinates) and laws other than 'adaptive'")
    if backend == "numpy":
        return "numpy"
    if two_link:
        return "numba"
    return "fused" if _pose_pair(sc) else "numpy"
