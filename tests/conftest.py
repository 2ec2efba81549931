"""Flights shared across test modules: each is flown once per session, on first use, and only read by the tests."""

import pytest

from formation.run.inprocess import fly_inprocess
from formation.run.over_mavlink import fly_mavlink
from formation.scenario.loader import load_scenario
from tests.paths import SCENARIOS


@pytest.fixture(scope="session")
def paper_arrow_inprocess():
    """paper_arrow (kinematic, default seed, the full 200 s) flown in one process."""
    return fly_inprocess(load_scenario(SCENARIOS / "paper_arrow.toml"))


@pytest.fixture(scope="session")
def paper_arrow_mavlink(tmp_path_factory):
    """paper_arrow (kinematic, default seed, the full 200 s) flown by the bridge and 5 agent processes.

    Returns (scenario, work_dir, result); the tlogs are in ``work_dir / "tlogs"``. Tests must not
    modify what is there (copy it first).
    """
    work = tmp_path_factory.mktemp("paper_arrow_mavlink")
    scenario = load_scenario(SCENARIOS / "paper_arrow.toml")
    return scenario, work, fly_mavlink(scenario, work)
