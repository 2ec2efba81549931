"""Seeded random initial states drawn from a scenario's start box (or its given states)."""

from __future__ import annotations

import math

import numpy as np

from formation.scenario.model import Scenario, ScenarioError
from mission.geometry import slot_position
from mission.obstacles import clearances

__all__ = ["initial_states"]


def initial_states(scenario: Scenario, seed: int, max_draws: int = 100_000) -> np.ndarray:
    """Seeded random initial states (vehicles, 5) from the scenario's start box (or its given ``states``).

    Each UAV is drawn uniformly in the box (position, course, speed), or, with
    ``behind_slot_m``, at a distance drawn from that range behind its own slot at t = 0
    along the reference course and up to ``lateral_jitter_m`` to either side; roll 0. It
    is redrawn until it is at least ``min_separation_m`` from the UAVs already placed and
    at least ``min_obstacle_clearance_m`` from every obstacle's circle.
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
        if box.behind_slot_m:
            north, east = _behind_slot(scenario, len(states), rng)
        else:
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


def _behind_slot(scenario: Scenario, vehicle: int, rng: np.random.Generator) -> tuple[float, float]:
    """(north, east) of one draw behind ``vehicle``'s slot at t = 0."""
    box = scenario.start
    ref = scenario.reference.at(0.0)
    c, s = math.cos(ref.psi_rad), math.sin(ref.psi_rad)
    slot_north, slot_east = slot_position(ref.north_m, ref.east_m, c, s, scenario.slots[vehicle])
    back = rng.uniform(*box.behind_slot_m)
    side = rng.uniform(-box.lateral_jitter_m, box.lateral_jitter_m)
    return slot_north - back * c - side * s, slot_east - back * s + side * c
