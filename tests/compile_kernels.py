"""Compile the kernels the suite runs, before its workers start (``tests/conftest.py``).

numba keeps compiled kernels in an on-disk cache (:mod:`armsync.fast`). Its cache is not
safe across processes for one function: two processes that compile two signatures of a
function at once can each write entry 1 of its index, and a later load runs the wrong
machine code (a segmentation fault, seen with two xdist workers). So the controller
process runs this module in three processes at once, on disjoint sets of compiled
functions (``urdf-sampled``: the sampled loop of :mod:`armsync.fast.urdf`; ``urdf-other``:
its other entry points; ``rest``: the two-link loop and the fused pose step), and each
worker then starts from a copy of that cache in a directory of its own.

Measured from fresh clones on 2 cores, cold cache, at a714565 (the URDF loops' records
size-free): these groups took 308 s, then 1301 tests 468 s on two workers, 14 min 4 s for
``./dev test`` in all, against 18 min 18 s for one process (d3573b0). Groups that also
compiled the recorded and continuous URDF loops and each pair's controller (13bb212) took
474 s and saved 41 s of the tests: 16 min 19 s in all. A kernel few tests need is cheaper
compiled in the worker that runs them, beside the other worker's tests. Before the
size-free records the workers lost (437 s, then 841 s): every pair of arm sizes compiled
every kernel again, in each worker. So ``./dev test`` runs two workers where the machine
has two cores (``ARMSYNC_TEST_WORKERS=1``: one process).
What a group misses still compiles in the worker that needs it: this is a head start,
never a condition of any test.

``python -m tests.compile_kernels GROUP`` (one of :data:`GROUPS`).
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np

import armsync
from armsync.config.hardware import PlantSettings
from armsync.live.controller import SyncController
from armsync.loop.state import initial_state, split_state, state_sizes
from armsync.results.result import Result


def _short(name: str, samples: int = 20, **sim: object) -> armsync.Scenario:
    sc = armsync.load_scenario(name)
    t_end = samples / sc.simulation.sample_rate_hz
    return dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, t_end=t_end,
                                                                  **sim))


def _run(sc: armsync.Scenario) -> Result:
    result = armsync.simulate(sc)
    if result.status != "ok":
        raise SystemExit(f"compile_kernels: {sc.name}: {result.status}")
    return result


def _controllers(name: str, backend: str, sources: tuple[str, ...]) -> None:
    """One sample of the controller of ``name`` on ``backend`` for each velocity source."""
    sc = _short(name, mode="sampled", backend=backend)  # the run: this group's kernels only
    res = _run(sc)
    for source in sources:
        fc = dataclasses.replace(sc.follower_control, velocity_source=source)
        ctrl = SyncController(dataclasses.replace(sc, follower_control=fc),
                              backend=backend)  # type: ignore[arg-type]
        q_m = res["q_m_meas"][0] if "q_m_meas" in res.signals else res["q_m"][0]
        tau = ctrl.command(float(res.t[0]), q_m, res["q"][0], res["dq"][0],
                           res["dx_m"][0] if source == "oracle" else None)
        assert np.all(np.isfinite(tau))


def urdf_sampled() -> None:
    """The sampled loop of URDF arms compiled end to end, for each size pair of the built-ins."""
    for name in ("ur5-to-ur10", "ur5-to-panda"):
        _run(_short(name, mode="sampled"))


def urdf_other() -> None:
    """The other URDF kernels: continuous, realistic (MuJoCo), the controller's sample."""
    for name in ("ur5-to-ur10", "ur5-to-panda"):
        _run(_short(name, mode="continuous"))
    _run(_short("so101-to-ur5"))  # MuJoCo, a recorded 5-joint leader
    _run(dataclasses.replace(_short("ur5-to-ur10", mode="sampled"),  # MuJoCo, 6 joints
                             plant=PlantSettings(backend="mujoco")))
    sc = _short("ur5-to-ur10", mode="sampled")  # no run here: urdf_sampled compiles its loop
    q_m, _, _, _, q, dq = split_state(initial_state(sc), *state_sizes(sc))
    for source in ("virtual-manipulator", "finite-difference"):
        fc = dataclasses.replace(sc.follower_control, velocity_source=source)
        ctrl = SyncController(dataclasses.replace(sc, follower_control=fc), backend="numba")
        assert np.all(np.isfinite(ctrl.command(0.0, q_m, q, dq, None)))


def rest() -> None:
    """Two-link arms on every engine, and the fused pose step of URDF arms."""
    for name in ("paper", "paper-recorded"):
        _run(_short(name, mode="sampled"))
    _run(_short("paper", mode="continuous"))
    realistic = _short("paper-realistic")
    _run(realistic)
    _run(dataclasses.replace(realistic, plant=PlantSettings()))
    _run(_short("paper-mujoco"))
    _controllers("paper", "numba", ("virtual-manipulator", "finite-difference"))
    for name in ("ur5-to-ur10", "so101-to-ur5"):
        _controllers(name, "fused", ("virtual-manipulator", "finite-difference"))


GROUPS = {"urdf-sampled": urdf_sampled, "urdf-other": urdf_other, "rest": rest}


if __name__ == "__main__":
    start = time.perf_counter()
    GROUPS[sys.argv[1]]()
    print(f"compile_kernels {sys.argv[1]}: {time.perf_counter() - start:.0f} s", flush=True)
