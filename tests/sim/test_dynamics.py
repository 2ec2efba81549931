"""Physics of the paper's model: the casadi model (controller) and the plant (sim) agree."""

import math

import numpy as np
import pytest

from controller.model import discrete_model_function, model_function
from mission.physics import GRAVITY_M_S2
from sim.kinematic_plant import KinematicPlantParams, kinematics, propagate


@pytest.mark.parametrize("roll_deg,speed", [(10.0, 120.0), (30.0, 150.0), (-20.0, 190.0)])
def test_coordinated_turn_rate_is_g_tan_roll_over_v(roll_deg, speed):
    roll = math.radians(roll_deg)
    params = KinematicPlantParams()
    state = np.array([0.0, 0.0, 0.3, speed, roll])
    path = propagate(state, np.array([speed, roll]), 20.0, params)
    rate = (path[-1, 2] - path[0, 2]) / 20.0
    assert rate == pytest.approx(GRAVITY_M_S2 * math.tan(roll) / speed, rel=1e-9)


def test_right_bank_turns_clockwise_in_ned():
    params = KinematicPlantParams()
    north_bound = np.array([0.0, 0.0, 0.0, 150.0, math.radians(30)])
    path = propagate(north_bound, np.array([150.0, math.radians(30)]), 5.0, params)
    assert path[-1, 2] > 0  # heading increases: north -> east, clockwise seen from above
    assert path[-1, 1] > 0  # and the aircraft drifts east (to its right)


def test_first_order_loops_reach_63_percent_after_one_time_constant():
    params = KinematicPlantParams(alpha_v_s=3.2, alpha_roll_s=0.6)
    state = np.array([0.0, 0.0, 0.0, 150.0, 0.0])
    path = propagate(state, np.array([160.0, 0.2]), 3.2, params)
    assert path[-1, 3] == pytest.approx(150 + 10 * (1 - math.exp(-1)), abs=1e-3)
    roll_path = propagate(state, np.array([150.0, 0.2]), 0.6, params)
    assert roll_path[-1, 4] == pytest.approx(0.2 * (1 - math.exp(-1)), abs=1e-6)


def test_casadi_model_matches_plant_derivative():
    f = model_function(3.2, 0.6)
    params = KinematicPlantParams(3.2, 0.6)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = np.array([rng.normal() * 1e3, rng.normal() * 1e3, rng.uniform(-3, 3), rng.uniform(100, 200), rng.uniform(-0.5, 0.5)])
        u = np.array([rng.uniform(100, 200), rng.uniform(-0.5, 0.5)])
        np.testing.assert_allclose(np.asarray(f(x, u)).ravel(), kinematics(0.0, x, u, params), rtol=1e-12)


def test_discrete_model_tracks_plant_along_a_trajectory():
    step = discrete_model_function(3.2, 0.6, 0.5, substeps=2)
    params = KinematicPlantParams(3.2, 0.6, step_s=0.01)
    x_model = x_plant = np.array([0.0, 0.0, 0.5, 150.0, 0.0])
    rng = np.random.default_rng(7)
    for _ in range(40):  # 20 s of changing commands
        u = np.array([rng.uniform(100, 200), rng.uniform(-0.5, 0.5)])
        x_model = np.asarray(step(x_model, u)).ravel()
        x_plant = propagate(x_plant, u, 0.5, params)[-1]
    assert np.hypot(*(x_model[:2] - x_plant[:2])) < 1.0  # metres after 3 km of flight
    assert abs(x_model[2] - x_plant[2]) < 1e-3
