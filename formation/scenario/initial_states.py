"""Seeded random initial states drawn from a scenario's start box (or its given states)."""

from __future__ import annotations

import math

import numpy as np

from formation.scenario.model import Scenario, ScenarioError
from mission.obstacles import clearances

__all__ = ["initial_states"]


def initial_states(scenario: Scenario, seed: int, max_draws: int = 100_000) -> np.ndarray:
    """Seeded random initial states (vehicles, 5) from the scenario's start box (or its given ``states``).

    Each UAV is drawn uniformly in the box (position, course, speed), roll 0, and redrawn
    until it is at least ``min_separation_m`` from the UAVs already placed and at least
    ``min_obstacle_clearance_m`` from every obstacle's circle.
    """
    box = scenario.start
    if box.states:
        return np.array([[s.north_m, s.east_m, s.course_rad, s.speed_m_s, 0.0] for s in box.states])
    rng = np.random.default_rng([seed, 0])
    states = []
    draws = 0
    while len(states) < scenario.vehicles:
        draws += 1
        if draws > max_draws:
            raise ScenarioError(
                f"{scenario.path}: start box too small to place {scenario.vehicles} UAVs "
                f"{box.min_separation_m} m apart and {box.min_obstacle_clearance_m} m from obstacles"
            )
        east = rng.uniform(*box.east_km) * 1000.0
        north = rng.uniform(*box.north_km) * 1000.0
        course = math.radians(rng.uniform(*box.course_deg))
        speed = rng.uniform(*box.speed_m_s)
        pos = np.array([north, east])
        if any(np.hypot(*(pos - s[:2])) < box.min_separation_m for s in states):
            continue
        if scenario.obstacles and clearances(pos, scenario.obstacles).min() < box.min_obstacle_clearance_m:
            continue
        states.append(np.array([north, east, course, speed, 0.0]))
    return np.array(states)
