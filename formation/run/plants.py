"""The aircraft a scenario flies: the kinematic plant or a JSBSim airframe, chosen by ``plant_spec``."""

from __future__ import annotations

import numpy as np

from formation.scenario.loader import KINEMATIC, Scenario
from sim.airframes import get_airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams
from sim.kinematic_plant import KinematicAircraft

__all__ = ["jsbsim_params", "build_aircraft"]


def jsbsim_params(scenario: Scenario) -> JsbsimPlantParams:
    """The JSBSim plant parameters of ``scenario`` (its aircraft, origin and altitude)."""
    airframe = get_airframe(scenario.plant_spec.partition(":")[2])
    return JsbsimPlantParams(airframe, scenario.origin, scenario.start.altitude_m)


def build_aircraft(scenario: Scenario, initial_states: np.ndarray) -> list:
    """One aircraft per row of ``initial_states``.

    Each has ``.state``, ``.advance(command, duration_s)`` (fine-step states) and
    ``.advance_positions(command, duration_s)`` (fine-step north/east only).
    """
    if scenario.plant_spec == KINEMATIC:
        return [KinematicAircraft(x0, scenario.plant, scenario.start.altitude_m) for x0 in initial_states]
    params = jsbsim_params(scenario)
    return [JsbsimAircraft(x0, params) for x0 in initial_states]
