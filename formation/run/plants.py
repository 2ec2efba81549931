"""The aircraft a scenario flies: the kinematic plant or a JSBSim airframe, chosen by ``plant_spec``."""

from __future__ import annotations

import numpy as np

from formation.scenario import KINEMATIC, Scenario, plant_airframe
from sim.airframes import Airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams
from sim.kinematic_plant import KinematicAircraft
from sim.plant import Plant

__all__ = ["scenario_airframe", "jsbsim_params", "build_aircraft"]


def scenario_airframe(scenario: Scenario) -> Airframe:
    """The JSBSim airframe ``scenario.plant_spec`` names (``jsbsim:<model>``; the default jet for ``jsbsim``)."""
    return plant_airframe(scenario.plant_spec)


def jsbsim_params(scenario: Scenario) -> JsbsimPlantParams:
    """The JSBSim plant parameters of ``scenario`` (its aircraft, origin and altitude)."""
    return JsbsimPlantParams(scenario_airframe(scenario), scenario.origin, scenario.start.altitude_m)


def build_aircraft(scenario: Scenario, initial_states: np.ndarray) -> list[Plant]:
    """One aircraft (a ``sim.plant.Plant``) per row of ``initial_states``, of the scenario's plant."""
    if scenario.plant_spec == KINEMATIC:
        return [KinematicAircraft(x0, scenario.plant, scenario.start.altitude_m) for x0 in initial_states]
    params = jsbsim_params(scenario)
    return [JsbsimAircraft(x0, params) for x0 in initial_states]
