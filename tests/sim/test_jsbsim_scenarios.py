"""The paper's scenarios and light_arrow flown against JSBSim airframes, default seed, in one process."""


import pytest

from formation.cli.main import main
from formation.run.inprocess import fly_inprocess
from formation.scenario.loader import ScenarioError, load_scenario
from tests.paths import SCENARIOS


def _fly(name: str, plant: str | None = None):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    return fly_inprocess(scenario if plant is None else scenario.with_overrides(plant=plant)).metrics


@pytest.fixture(scope="module")
def arrow_jet():
    return _fly("paper_arrow", "jsbsim")


@pytest.mark.jsbsim
@pytest.mark.slow
def test_paper_arrow_with_the_default_jet_meets_the_bars(arrow_jet):
    m = arrow_jet
    assert m["plant"] == "jsbsim:A4"
    assert m["collisions"] == 0 and m["obstacle_incursions"] == 0 and m["command_violations"] == 0
    assert m["rendezvous_time_s"] is not None and m["rendezvous_time_s"] <= 150.0
    assert m["formation_error_max_m"] <= 60.0
    assert m["obstacle_avoidance_steps"] > 0 and m["collision_avoidance_steps"] > 0


@pytest.mark.jsbsim
@pytest.mark.slow
def test_paper_sharp_turn_with_the_default_jet_is_safe():
    m = _fly("paper_sharp_turn", "jsbsim")
    assert m["collisions"] == 0 and m["obstacle_incursions"] == 0 and m["command_violations"] == 0


@pytest.mark.jsbsim
@pytest.mark.slow
def test_light_arrow_with_the_cessna_forms_up_safely():
    m = _fly("light_arrow")
    assert m["plant"] == "jsbsim:c172x"
    assert m["collisions"] == 0 and m["obstacle_incursions"] == 0 and m["command_violations"] == 0
    assert m["rendezvous_time_s"] is not None
    assert m["formation_error_max_settled_m"] <= 30.0  # a 100 m arrow, held within 30 m once formed


def test_scenario_outside_the_aircraft_envelope_is_refused_before_flying(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(SCENARIOS / "paper_arrow.toml"), "--plant", "jsbsim:c172x", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2 and not out.exists() and "flying" not in captured.out
    assert "jsbsim:c172x" in captured.err and "maximum airspeed 58 m/s" in captured.err and "200" in captured.err
    with pytest.raises(ScenarioError, match="unknown aircraft 'B52'"):
        load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant="jsbsim:B52")
