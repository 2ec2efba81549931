"""The aircraft a scenario flies: the kinematic plant or a JSBSim airframe, chosen by ``plant_spec``."""

from __future__ import annotations

import numpy as np

from formation.scenario import KINEMATIC, Scenario, plant_airframe
from sim.airframes import Airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams
from sim.kinematic_plant import KinematicAircraft
from sim.plant import Plant

__all__ = ["scenario_airframe", "jsbsim_params", "build_aircraft", "sensor_seed"]


def scenario_airframe(scenario: Scenario) -> Airframe:
    """The JSBSim airframe ``scenario.plant_spec`` names (``jsbsim:<model>``; the default jet for ``jsbsim``)."""
    return plant_airframe(scenario.plant_spec)


def jsbsim_params(scenario: Scenario) -> JsbsimPlantParams:
    """The JSBSim plant parameters of ``scenario`` (its aircraft, origin and altitude)."""
    return JsbsimPlantParams(scenario_airframe(scenario), scenario.origin, scenario.start.altitude_m, wind=scenario.wind)


def build_aircraft(scenario: Scenario, initial_states: np.ndarray) -> list[Plant]:
    """One aircraft (a ``sim.plant.Plant``) per row of ``initial_states``, of the scenario's plant."""
    if scenario.plant_spec == KINEMATIC:
        return [KinematicAircraft(x0, scenario.plant, scenario.start.altitude_m, scenario.wind) for x0 in initial_states]
    params = jsbsim_params(scenario)
    return [JsbsimAircraft(x0, params, turbulence_seed=sensor_seed(scenario, i)) for i, x0 in enumerate(initial_states)]


def sensor_seed(scenario: Scenario, vehicle_index: int) -> int:
    """The seed of vehicle ``vehicle_index``'s sensors and turbulence: the scenario's seed and the vehicle, apart."""
    return (1_000_003 * scenario.seed + 7919 * (vehicle_index + 1)) % (2**31 - 1)
