"""Scenario files: what is flown (aircraft, mission, controller settings), read and validated once."""

from formation.scenario.loader import Scenario, ScenarioError, builtin_scenarios, initial_states, load_scenario

__all__ = ["Scenario", "ScenarioError", "builtin_scenarios", "initial_states", "load_scenario"]
