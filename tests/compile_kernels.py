"""Compile the kernels the suite runs, before its workers start (``tests/conftest.py``).

numba keeps compiled kernels in an on-disk cache (:mod:`armsync.fast`); two pytest-xdist
workers that need the same kernel at once would each compile it (a URDF loop takes a
minute or two). So the controller process runs this module twice at once, one group of
kernels each, short runs and one controller sample per kind, and the workers then load
every kernel from the cache. What a group misses still compiles in the worker that needs
it: this is a head start, never a condition of any test.

``python -m tests.compile_kernels GROUP`` (``urdf`` or ``rest``).
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np

import armsync
from armsync.config.hardware import PlantSettings
from armsync.live.controller import SyncController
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


def _controllers(sc: armsync.Scenario, backend: str, sources: tuple[str, ...]) -> None:
    """One sample of the controller of ``sc`` on ``backend`` for each velocity source."""
    res = _run(dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation,
                                                                      mode="sampled")))
    for source in sources:
        fc = dataclasses.replace(sc.follower_control, velocity_source=source)
        ctrl = SyncController(dataclasses.replace(sc, follower_control=fc),
                              backend=backend)  # type: ignore[arg-type]
        q_m = res["q_m_meas"][0] if "q_m_meas" in res.signals else res["q_m"][0]
        tau = ctrl.command(float(res.t[0]), q_m, res["q"][0], res["dq"][0],
                           res["dx_m"][0] if source == "oracle" else None)
        assert np.all(np.isfinite(tau))


def urdf() -> None:
    """URDF arms of equal size (ur5-to-ur10): every engine and the controller."""
    _run(_short("ur5-to-ur10", mode="sampled"))
    _run(_short("ur5-to-ur10", mode="continuous"))
    _controllers(_short("ur5-to-ur10"), "numba", ("virtual-manipulator",))
    _controllers(_short("ur5-to-ur10"), "fused", ("virtual-manipulator", "finite-difference"))


def rest() -> None:
    """Two-link arms on every engine; URDF arms of different sizes."""
    for name in ("paper", "paper-recorded"):
        _run(_short(name, mode="sampled"))
    _run(_short("paper", mode="continuous"))
    realistic = _short("paper-realistic")
    _run(realistic)
    _run(dataclasses.replace(realistic, plant=PlantSettings()))
    _run(_short("paper-mujoco"))
    _controllers(_short("paper"), "numba", ("virtual-manipulator", "finite-difference"))
    _run(_short("ur5-to-panda", mode="sampled"))
    _run(_short("so101-to-ur5"))
    _controllers(_short("so101-to-ur5"), "fused", ("virtual-manipulator", "finite-difference"))


GROUPS = {"urdf": urdf, "rest": rest}

if __name__ == "__main__":
    start = time.perf_counter()
    GROUPS[sys.argv[1]]()
    print(f"compile_kernels {sys.argv[1]}: {time.perf_counter() - start:.0f} s", flush=True)
