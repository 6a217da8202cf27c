"""The arguments every engine hands the composed loop: records and the arms' parameters."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from armsync.config import Scenario
from armsync.control.params import follower_params, leader_params


class LoopArgs(NamedTuple):
    """Records ``PL``, ``PF`` and the arms as the laws know them and as the plants have them.

    ``compiled`` tells whether the loop of :mod:`armsync.fast.planar2` runs (then the
    arms are coefficient vectors) or :data:`armsync.engines.loop.NUMPY_LOOP` (model
    objects).
    """

    compiled: bool
    PL: np.ndarray
    PF: np.ndarray
    c_m: Any
    c: Any
    c_pm: Any
    c_p: Any


def loop_args(sc: Scenario) -> LoopArgs:
    """The loop arguments of ``sc`` for the backend :func:`resolve_backend` chooses."""
    from armsync.controller import resolve_backend

    compiled = resolve_backend(sc, sc.simulation.backend) == "numba"
    lead, fol = sc.leader, sc.follower
    arms = ((lead.coeffs, fol.coeffs) if compiled  # type: ignore[attr-defined]
            else (lead, fol))
    # the plants are the arms of the scenario: the laws know them exactly
    return LoopArgs(compiled, leader_params(sc), follower_params(sc), arms[0], arms[1],
                    arms[0], arms[1])
