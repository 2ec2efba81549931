"""The paper's two simulations, default seed: the bars of issue 2, and the paper's findings."""

import math

import numpy as np
import pytest

from formation.run.inprocess import fly_inprocess
from formation.scenario.loader import load_scenario
from tests.paths import SCENARIOS

pytestmark = pytest.mark.slow  # each flies a whole 200 s scenario


@pytest.fixture(scope="module")
def arrow(paper_arrow_inprocess):
    return paper_arrow_inprocess  # tests/conftest.py: the same flight tests/agent/test_agents.py compares with MAVLink


@pytest.fixture(scope="module")
def sharp():
    return fly_inprocess(load_scenario(SCENARIOS / "paper_sharp_turn.toml"))


def test_paper_arrow_forms_up_safely_and_exercises_both_penalties(arrow):
    m = arrow.metrics
    assert m["rendezvous_time_s"] is not None and m["rendezvous_time_s"] <= 120.0
    assert m["formation_error_max_m"] < 50.0  # under the rendezvous threshold from then on
    assert m["formation_error_max_settled_m"] <= 30.0  # straight legs and the 0.02 rad/s turn
    assert m["collisions"] == 0 and m["obstacle_incursions"] == 0 and m["command_violations"] == 0
    assert m["min_separation_m"] >= 100.0 and m["min_obstacle_clearance_m"] >= 50.0
    assert m["obstacle_avoidance_steps"] > 0 and m["collision_avoidance_steps"] > 0


def test_sharp_turn_saturates_roll_and_recovers(arrow, sharp):
    rec, m = sharp.record, sharp.metrics
    in_turn = (rec.time_s >= 100.0) & (rec.time_s <= 150.0)
    at_limit = np.isclose(np.abs(rec.command[in_turn, :, 1]), math.radians(30.0), atol=1e-6)
    assert at_limit.any(axis=0).any()  # some vehicle's roll command sits at the limit
    assert at_limit.sum() >= 10
    assert m["formation_error_max_settled_m"] > 2 * arrow.metrics["formation_error_max_settled_m"]
    assert m["collisions"] == 0 and m["obstacle_incursions"] == 0
    assert rec.distance_error_m[-1].max() < 50.0  # every error back below 50 m by t = 200 s
