"""The controller in wind: the slot's track as the air sees it, and predictions that fly the wind triangle."""

import math

import numpy as np
import pytest

from controller import FormationNmpc
from controller.air_track import air_relative_track
from formation.scenario.loader import load_scenario
from mission.physics import GRAVITY_M_S2
from mission.wind import Wind
from sim.kinematic_plant import KinematicPlantParams, propagate
from tests.paths import SCENARIOS


def test_air_track_of_a_straight_slot_is_ground_velocity_minus_wind():
    track = np.array([[0.0, 0.0, 0.0, 1.0, 150.0, 0.0]])  # east at 150 m/s
    air = air_relative_track(track, (-10.0, 0.0))  # 10 m/s from the north
    assert air[0, 4] == pytest.approx(math.hypot(150.0, 10.0))
    assert math.atan2(air[0, 3], air[0, 2]) == pytest.approx(math.atan2(150.0, 10.0))  # crabbed into the wind
    assert air_relative_track(track, (0.0, 0.0)) is track  # still air: untouched


def test_air_track_roll_turns_the_air_velocity_at_the_rate_the_wind_triangle_needs():
    """A slot turning at w: the air course's rate from the roll equals the finite difference of the air course."""
    w, v, dt = 0.02, 150.0, 0.01
    roll = math.atan(v * w / GRAVITY_M_S2)
    psi = np.array([0.3, 0.3 + w * dt])
    track = np.column_stack([np.zeros(2), np.zeros(2), np.cos(psi), np.sin(psi), np.full(2, v), np.full(2, roll)])
    air = air_relative_track(track, (4.0, -9.0))
    air_course = np.unwrap(np.arctan2(air[:, 3], air[:, 2]))
    rate_from_roll = GRAVITY_M_S2 * math.tan(air[0, 5]) / air[0, 4]
    assert rate_from_roll == pytest.approx((air_course[1] - air_course[0]) / dt, rel=1e-3)


def test_predictions_fly_the_wind_triangle_as_the_plant_does():
    scenario = load_scenario(SCENARIOS / "paper_arrow.toml")
    nmpc = FormationNmpc(scenario.nmpc, scenario.mission(1))
    wind = Wind(12.0, 30.0)
    state = np.array([3500.0, 2500.0, 1.4, 150.0, 0.1])
    result = nmpc.step(2.0, state, (), wind.steady_ne)
    x = state.copy()
    params = KinematicPlantParams(scenario.nmpc.alpha_v_s, scenario.nmpc.alpha_roll_s, 0.005)
    for k, u in enumerate(result.planned_commands):
        x = propagate(x, u, scenario.nmpc.sample_time_s, params, wind)[-1]
        assert np.hypot(*(result.predicted_states[k + 1, :2] - x[:2])) < 0.5  # RK4 at 2 substeps against 200 Hz
    still = FormationNmpc(scenario.nmpc, scenario.mission(1)).step(2.0, state, ())
    drift = result.predicted_states[-1, :2] - still.predicted_states[-1, :2]
    assert np.linalg.norm(drift) > 20.0  # the wind moved the prediction (about 12 m/s x 2.5 s)
    with pytest.raises(ValueError, match="wind must be 2 finite numbers"):
        nmpc.step(2.5, state, (), (float("nan"), 0.0))
