"""Head-on with the paper's protected zones: the pair look-ahead separates them, and only one yields."""

import pytest

from formation.run.inprocess import fly_inprocess
from formation.scenario import load_scenario
from tests.paths import TEST_DATA

HEAD_ON = TEST_DATA / "head_on_paper_zones.toml"


def test_safe_mode_passes_head_on_well_clear_and_only_one_yields():
    scenario = load_scenario(HEAD_ON)
    assert scenario.nmpc.penalty == "safe" and scenario.nmpc.safety.protected_radius_m == 200.0
    result = fly_inprocess(scenario)
    assert result.metrics["collisions"] == 0
    assert result.metrics["min_separation_m"] >= 150.0
    lag = scenario.nmpc.priority_lag_steps  # before a common stamp is heard both yield
    yielded = result.record.collision_avoidance[lag:].any(axis=0)
    assert yielded.tolist().count(True) == 1


@pytest.mark.parametrize("penalty", ["smooth", "paper"])
def test_without_the_look_ahead_the_protected_zone_is_too_small_to_pass(penalty):
    """The reproducer: 2 d_D = 400 m is 1.3 s of closing at 300 m/s, less than a roll-in takes."""
    result = fly_inprocess(load_scenario(HEAD_ON).with_overrides(penalty=penalty))
    assert result.metrics["min_separation_m"] < 2 * 20.0  # a collision
