"""The arguments every engine hands the composed loop: records and the arms' parameters."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from armsync.config import Scenario
from armsync.control.params import follower_params, leader_params


class LoopArgs(NamedTuple):
    """Records ``PL``, ``PF`` and the arms as the laws know them and as the plants have them.

    ``backend`` (from :func:`~armsync.controller.resolve_backend`): ``"numba"`` runs the
    loop of :mod:`armsync.fast.planar2` (the arms are coefficient vectors), the others
    :func:`armsync.engines.loop.python_loop` (model objects).
    """

    backend: str
    PL: np.ndarray
    PF: np.ndarray
    c_m: Any
    c: Any
    c_pm: Any
    c_p: Any

    @property
    def compiled(self) -> bool:
        """Whether the compiled two-link loop runs."""
        return self.backend == "numba"


def loop_args(sc: Scenario) -> LoopArgs:
    """The loop arguments of ``sc`` for the backend :func:`resolve_backend` chooses."""
    from armsync.backend import resolve_backend

    backend = resolve_backend(sc, sc.simulation.backend)
    models = (sc.leader, sc.controller_follower, sc.leader, sc.follower)
    arms = [m.coeffs for m in models] if backend == "numba" else models  # type: ignore[attr-defined]
    # the plants are the arms of the scenario; the follower law knows its model of
    # [follower_control.model] (exact without that table); the leader's tracker knows its own
    return LoopArgs(backend, leader_params(sc), follower_params(sc), *arms)
