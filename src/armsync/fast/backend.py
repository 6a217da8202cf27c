"""The one place where an implementation (backend) is chosen for a scenario."""

from __future__ import annotations

from typing import Literal

from armsync.config.scenario import Scenario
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


def compiled_reason(sc: Scenario) -> str:
    """Why the whole loop of ``sc`` cannot be compiled ("" when it can).

    Two-link arms always can; URDF arms in rows of the pose can when every joint is
    revolute or prismatic (:func:`armsync.models.chain.chain_of`) and the law is not the
    adaptive one (:mod:`armsync.fast.urdf` says why).
    """
    from armsync.models.planar2 import Planar2
    from armsync.models.urdf_terms import has_arrays

    arms = (sc.leader, sc.controller_follower, sc.follower)
    if all(isinstance(a, Planar2) for a in arms):
        return ""
    if sc.follower_control.law == "adaptive":
        return ("the adaptive law on URDF arms runs numpy (its compiled regressor made the "
                "cold compile ten times longer)")
    for a in arms:
        reason = has_arrays(a)
        if reason:
            return reason
    return ""


def resolve_backend(sc: Scenario, backend: Backend) -> Literal["numba", "fused", "numpy"]:
    """The implementation a scenario gets (the only place a backend is chosen).

    ``"auto"``: ``"numba"`` (everything compiled) for two-link arms and for URDF arms in
    rows of the pose (``pose-zyx``, ``position``, ``position-yaw``, component lists; any
    ``n >= m``) with a law other than the adaptive one (:func:`compiled_reason`),
    ``"numpy"`` otherwise (numba is a core dependency). ``"fused"`` (the fewest Pinocchio
    calls + one compiled call for the laws) is chosen only by name. Every backend runs the
    same functions of :mod:`armsync.control`, compiled or not.
    """
    if backend == "numba":
        reason = compiled_reason(sc)
        if reason:
            raise InputError(f"simulation.backend: 'numba' cannot compile this scenario: "
                             f"{reason}")
    if backend == "fused" and not _pose_pair(sc):
        raise InputError("simulation.backend: 'fused' covers URDF arms in rows of the pose "
                         "(not planar coordinates) and laws other than 'adaptive'")
    if backend in ("numpy", "fused", "numba"):
        return backend
    return "numpy" if compiled_reason(sc) else "numba"
