"""JSBSim in wind: the steady wind's property mapping, the air-relative state, turbulence seeded."""

import math

import numpy as np
import pytest

from mission.geodetic import GeodeticOrigin
from mission.wind import Wind
from sim.airframes import get_airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams

ORIGIN = GeodeticOrigin(-35.363261, 149.165230, 584.0)
pytestmark = pytest.mark.jsbsim


def _a4(wind: Wind, course_rad: float = math.pi / 2, seed: int = 0) -> JsbsimAircraft:
    params = JsbsimPlantParams(get_airframe("A4"), ORIGIN, 3000.0, wind=wind)
    return JsbsimAircraft(np.array([0.0, 0.0, course_rad, 150.0, 0.0]), params, turbulence_seed=seed)


@pytest.mark.parametrize("speed,from_deg", [(10.0, 0.0), (15.0, 90.0), (10.0, 225.0)])
def test_steady_wind_drifts_a_trimmed_aircraft_by_wind_times_time(speed, from_deg):
    """Trimmed in the wind and flying straight east at 150 m/s airspeed: displaced by (air velocity + wind) x 20 s."""
    wind = Wind(speed, from_deg)
    aircraft = _a4(wind)
    x0 = aircraft.state.copy()
    assert x0[3] == pytest.approx(150.0, abs=0.01)  # true airspeed, not ground speed
    assert x0[2] == pytest.approx(math.pi / 2, abs=1e-4)  # the air-relative course
    aircraft.advance(np.array([150.0, 0.0]), 20.0)
    flown = aircraft.state[:2] - x0[:2]
    air = 150.0 * 20.0 * np.array([math.cos(aircraft.state[2]), math.sin(aircraft.state[2])])
    expected = np.array([0.0, 3000.0]) + wind.steady_ne * 20.0
    np.testing.assert_allclose(flown, expected, atol=15.0)  # 0.5 % of 3 km: the heading hold's own wander
    drift = flown - air  # what the air velocity does not explain: the wind
    np.testing.assert_allclose(drift, wind.steady_ne * 20.0, atol=4.0)
    snap = aircraft.snapshot()
    ground = np.array([snap.velocity_north_m_s, snap.velocity_east_m_s])
    air_now = snap.airspeed_m_s * np.array([math.cos(aircraft.state[2]), math.sin(aircraft.state[2])])
    np.testing.assert_allclose(ground - air_now, wind.steady_ne, atol=0.05)  # the state is the triangle's air side


def test_still_air_course_is_the_ground_track():
    aircraft = _a4(Wind())
    aircraft.advance(np.array([150.0, math.radians(20)]), 5.0)
    snap = aircraft.snapshot()
    assert math.atan2(snap.velocity_east_m_s, snap.velocity_north_m_s) == pytest.approx(
        math.remainder(aircraft.state[2], 2 * math.pi), abs=1e-9)


def test_turbulence_is_seeded_and_moves_the_aircraft():
    wind = Wind(5.0, 45.0, turbulence="moderate")
    paths = []
    for seed in (3, 3, 4):
        aircraft = _a4(wind, seed=seed)
        paths.append(aircraft.advance(np.array([150.0, 0.0]), 10.0))
    assert np.array_equal(paths[0], paths[1])  # the same seed: the same air
    assert not np.array_equal(paths[0], paths[2])
    assert np.ptp(paths[0][:, 3]) > 0.5  # the airspeed is buffeted
    still = _a4(Wind(5.0, 45.0)).advance(np.array([150.0, 0.0]), 10.0)
    assert np.ptp(still[:, 3]) < 0.1
