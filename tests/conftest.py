"""Shared fixtures: the expensive closed-loop runs are made once per test session."""

from __future__ import annotations

import dataclasses

import pytest

import armsync
from armsync.config import Scenario
from armsync.results.result import Result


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
