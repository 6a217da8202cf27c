"""The arguments every engine hands the composed loop: records and the arms' parameters."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from armsync.config.scenario import Scenario
from armsync.control.params import follower_params, leader_params
from armsync.fast.backend import resolve_backend
from armsync.fast.family import compiled_arm, compiled_module, compiled_records


class LoopArgs(NamedTuple):
    """Records ``PL``, ``PF`` and the arms as the laws know them and as the plants have them.

    ``backend`` (from :func:`~armsync.live.controller.resolve_backend`): ``"numba"`` runs the
    compiled loop of the arms' family (:func:`armsync.fast.family.compiled_module`; the
    arms are its arrays), the others :func:`armsync.fast.family.python_loop` (model
    objects).
    """

    backend: str
    PL: np.ndarray
    PF: np.ndarray
    c_m: Any
    c: Any
    c_pm: Any
    c_p: Any
    scenario: Scenario

    @property
    def compiled(self) -> bool:
        """Whether the compiled loop runs (:attr:`module`)."""
        return self.backend == "numba"

    @property
    def module(self) -> Any:
        """The compiled loop's entry points (backend ``"numba"`` only)."""
        return compiled_module(self.scenario)


def loop_args(sc: Scenario) -> LoopArgs:
    """The loop arguments of ``sc`` for the backend :func:`resolve_backend` chooses."""
    backend = resolve_backend(sc, sc.simulation.backend)
    models = (sc.leader, sc.controller_follower, sc.leader, sc.follower)
    if backend == "numba":

        arms: Any = [compiled_arm(m, sc) for m in models]
    else:
        arms = models
    # the plants are the arms of the scenario; the follower law knows its model of
    # [follower_control.model] (exact without that table); the leader's tracker knows its own
    PL, PF = (compiled_records(sc, P) for P in (leader_params(sc), follower_params(sc)))
    return LoopArgs(backend, PL, PF, arms[0], arms[1], arms[2], arms[3], sc)
