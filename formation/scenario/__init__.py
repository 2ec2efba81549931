"""Scenario files: what is flown (aircraft, mission, controller settings), read and validated once.

``model`` holds what a scenario is (validated on construction), ``keys`` which file key sets
which field, ``reader`` the walk of the TOML tables, ``loader`` the files (by path or built-in
name) and ``initial_states`` the seeded start.
"""

from formation.scenario.initial_states import initial_states
from formation.scenario.loader import BUILTIN_SCENARIOS, builtin_scenarios, load_scenario, scenario_path
from formation.scenario.model import (
                                      KINEMATIC,
                                      GivenState,
                                      Scenario,
                                      ScenarioError,
                                      StartBox,
                                      check_plant,
                                      jsbsim_plant_of,
                                      normalise_plant_spec,
                                      plant_airframe,
)

__all__ = ["Scenario", "ScenarioError", "StartBox", "GivenState", "KINEMATIC", "BUILTIN_SCENARIOS", "builtin_scenarios",
           "check_plant", "initial_states", "load_scenario", "normalise_plant_spec", "plant_airframe", "jsbsim_plant_of",
           "scenario_path"]
