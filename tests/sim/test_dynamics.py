"""Physics of the paper's model: the casadi model (controller) and the plant (sim) agree."""

import math

import numpy as np
import pytest

from controller.model import discrete_model_function, model_function
from mission.physics import GRAVITY_M_S2
from mission.wind import Wind, wind_ne_from
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams, kinematics, propagate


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
        w = rng.normal(size=2) * 10
        np.testing.assert_allclose(np.asarray(f(x, u, w)).ravel(), kinematics(0.0, x, u, params, tuple(w)), rtol=1e-12)


def test_discrete_model_tracks_plant_along_a_trajectory():
    step = discrete_model_function(3.2, 0.6, 0.5, substeps=2)
    params = KinematicPlantParams(3.2, 0.6, step_s=0.01)
    x_model = x_plant = np.array([0.0, 0.0, 0.5, 150.0, 0.0])
    rng = np.random.default_rng(7)
    wind = Wind(12.0, 200.0)
    for _ in range(40):  # 20 s of changing commands, in a 12 m/s wind
        u = np.array([rng.uniform(100, 200), rng.uniform(-0.5, 0.5)])
        x_model = np.asarray(step(x_model, u, wind.steady_ne)).ravel()
        x_plant = propagate(x_plant, u, 0.5, params, wind)[-1]
    assert np.hypot(*(x_model[:2] - x_plant[:2])) < 1.0  # metres after 3 km of flight
    assert abs(x_model[2] - x_plant[2]) < 1e-3


@pytest.mark.parametrize("speed,from_deg", [(10.0, 0.0), (15.0, 90.0), (7.5, 225.0)])
def test_wind_triangle_ground_track_is_air_velocity_plus_wind(speed, from_deg):
    """Straight flight in a steady wind: the ground displacement is airspeed along the heading plus wind x time."""
    heading, airspeed, t = 0.7, 150.0, 30.0
    aircraft = KinematicAircraft(np.array([0.0, 0.0, heading, airspeed, 0.0]), KinematicPlantParams(), 100.0,
                                 Wind(speed, from_deg))
    aircraft.advance(np.array([airspeed, 0.0]), t)
    wind_ne = wind_ne_from(speed, from_deg)
    expected = t * (airspeed * np.array([math.cos(heading), math.sin(heading)]) + wind_ne)
    np.testing.assert_allclose(aircraft.state[:2], expected, atol=1e-6)
    snap = aircraft.snapshot()
    assert snap.airspeed_m_s == pytest.approx(airspeed)
    assert snap.yaw_rad == pytest.approx(heading)  # the heading stays the air-relative course
    ground = airspeed * np.array([math.cos(heading), math.sin(heading)]) + wind_ne
    assert (snap.velocity_north_m_s, snap.velocity_east_m_s) == pytest.approx(tuple(ground))


def test_wind_from_the_north_blows_south():
    assert wind_ne_from(10.0, 0.0) == pytest.approx([-10.0, 0.0])
    assert wind_ne_from(10.0, 270.0) == pytest.approx([0.0, 10.0])  # a west wind blows east


def test_turn_in_wind_drifts_the_circle_downwind():
    """A full coordinated turn in wind: the heading comes round in 2 pi v / (g tan roll); the circle moves wind x time."""
    roll, v = math.radians(30), 150.0
    period = 2 * math.pi * v / (GRAVITY_M_S2 * math.tan(roll))
    wind = Wind(10.0, 90.0)
    aircraft = KinematicAircraft(np.array([0.0, 0.0, 0.0, v, roll]), KinematicPlantParams(step_s=0.005), 100.0, wind)
    aircraft.advance(np.array([v, roll]), period)
    assert aircraft.state[2] == pytest.approx(2 * math.pi, rel=1e-9)
    np.testing.assert_allclose(aircraft.state[:2], wind.steady_ne * period, atol=1e-3)


def test_gust_is_one_minus_cosine_and_kinematic_plant_refuses_turbulence():
    wind = Wind(0.0, 0.0, gust_m_s=6.0, gust_period_s=30.0, gust_duration_s=6.0)
    assert wind.gust_factor(0.0) == 0.0 and wind.gust_factor(3.0) == pytest.approx(1.0)
    assert wind.gust_factor(10.0) == 0.0 and wind.gust_factor(33.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="turbulence"):
        KinematicAircraft(np.array([0.0, 0.0, 0.0, 150.0, 0.0]), KinematicPlantParams(), 0.0, Wind(turbulence="light"))


@pytest.mark.parametrize("wind", [None, Wind(10.0, 45.0), Wind(5.0, 200.0, gust_m_s=4.0)])
def test_fleet_integration_is_bit_equal_to_one_by_one(wind):
    from sim.fleet import advance_positions_together

    rng = np.random.default_rng(11)
    n = 7
    states = np.column_stack([rng.normal(size=(n, 2)) * 1e3, rng.uniform(-3, 3, n), rng.uniform(100, 200, n),
                              rng.uniform(-0.5, 0.5, n)])
    params = KinematicPlantParams()
    alone = [KinematicAircraft(x, params, 100.0, wind) for x in states]
    fleet = [KinematicAircraft(x, params, 100.0, wind) for x in states]
    for _ in range(6):
        commands = np.column_stack([rng.uniform(100, 200, n), rng.uniform(-0.5, 0.5, n)])
        one_by_one = np.stack([a.advance_positions(c, 0.5) for a, c in zip(alone, commands)], axis=1)
        together = advance_positions_together(fleet, commands, 0.5)
        assert np.array_equal(together, one_by_one)
    assert all(np.array_equal(a.state, b.state) and a.altitude_m == b.altitude_m for a, b in zip(alone, fleet))
    assert all(a.snapshot() == b.snapshot() for a, b in zip(alone, fleet))


def test_snapshot_rates_are_the_kinematics_bit_for_bit():
    """The snapshot's yaw and roll rates, computed on floats, are eq. (2.1)'s (``kinematics``) to the last bit."""
    rng = np.random.default_rng(3)
    for _ in range(2000):
        state = np.array([rng.uniform(-1e4, 1e4), rng.uniform(-1e4, 1e4), rng.uniform(-10, 10), rng.uniform(1, 300),
                          rng.uniform(-1.5, 1.5)])
        aircraft = KinematicAircraft(state, KinematicPlantParams(alpha_roll_s=rng.uniform(0.1, 3.0)))
        aircraft.flown(state, np.array([rng.uniform(50, 250), rng.uniform(-1, 1)]), 0.01)
        rates = kinematics(0.0, aircraft.state, aircraft._last_command, aircraft.params)
        snap = aircraft.snapshot()
        assert snap.roll_rate_rad_s == float(rates[4])
        assert snap.yaw_rate_rad_s == float(rates[2]) * math.cos(float(state[4]))
