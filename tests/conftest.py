"""Shared fixtures: the expensive closed-loop runs are made once per test session.

Under pytest-xdist (``./dev test`` without arguments runs ``-n 2`` on two cores) the controller
process compiles the kernels first, three processes at once on disjoint functions
(:mod:`tests.compile_kernels`), and each worker starts from a copy of that cache in a
directory of its own: numba's cache is not safe for two processes compiling signatures of
one function at once.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import armsync
from armsync.config import Scenario
from armsync.fast import cache_dir
from armsync.results.result import Result

ROOT = Path(__file__).resolve().parents[1]


def _shared_cache() -> Path:
    """The numba cache the controller fills: ``$NUMBA_CACHE_DIR``, else armsync's own."""
    return Path(os.environ.get("ARMSYNC_TEST_SHARED_CACHE") or os.environ.get(
        "NUMBA_CACHE_DIR") or cache_dir())


def pytest_configure(config: pytest.Config) -> None:
    """A worker: a private numba cache, a copy of the one the controller filled."""
    worker = getattr(config, "workerinput", {}).get("workerid")
    if worker is None:
        os.environ["ARMSYNC_TEST_SHARED_CACHE"] = str(_shared_cache())
        return
    import numba

    shared = _shared_cache()
    mine = shared.with_name(f"{shared.name}-{worker}")
    if shared.is_dir():
        shutil.copytree(shared, mine, dirs_exist_ok=True)
    os.environ["NUMBA_CACHE_DIR"] = str(mine)  # the runs the tests start as processes too
    numba.config.CACHE_DIR = str(mine)  # type: ignore[attr-defined]


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the kernels before xdist's workers start (the controller only)."""
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None) \
            or os.environ.get("ARMSYNC_TEST_NO_PRECOMPILE"):
        return
    start = time.perf_counter()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(_shared_cache())}
    procs = [subprocess.Popen([sys.executable, "-m", "tests.compile_kernels", group],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, env=env)
             for group in ("urdf-sampled", "urdf-other", "rest")]
    outputs = [p.communicate()[0] for p in procs]
    for p, out in zip(procs, outputs, strict=True):
        if p.returncode != 0:  # the tests that need the kernel will say why
            sys.stderr.write(f"tests/compile_kernels.py failed (rc {p.returncode}):\n{out}")
    sys.stderr.write(f"kernels compiled or loaded in {time.perf_counter() - start:.0f} s\n")


def with_sim(sc: Scenario, **changes: object) -> Scenario:
    """``sc`` with some simulation settings replaced."""
    return dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, **changes))


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return armsync.load_scenario("paper")


@pytest.fixture(scope="session")
def paper_continuous(paper: Scenario) -> Result:
    return armsync.simulate(paper)


@pytest.fixture(scope="session")
def paper_sampled(paper: Scenario) -> Result:
    return armsync.simulate(with_sim(paper, mode="sampled"))


@pytest.fixture(scope="session")
def approx_model() -> Result:
    return armsync.simulate(armsync.load_scenario("paper-approx-model"))
