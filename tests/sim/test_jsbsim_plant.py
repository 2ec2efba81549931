"""JSBSim airframes behind the inner loop: trim, step responses, turns, the plant interface."""

import math

import numpy as np
import pytest

from formation.identify.airframe import identify_airframe
from formation.identify.first_order_fit import fit_first_order, simulate_first_order
from mission.geodetic import GeodeticOrigin
from mission.physics import GRAVITY_M_S2
from sim.airframes import AIRFRAMES, DEFAULT_AIRFRAME, AirframeError, get_airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams, load_with_inner_loop

ORIGIN = GeodeticOrigin(-35.363261, 149.165230, 584.0)
ALTITUDE_M = {"A4": 3000.0, "f16": 3000.0, "c172x": 1000.0}


def _aircraft(model: str, speed: float | None = None, course_rad: float = math.pi / 2) -> JsbsimAircraft:
    airframe = get_airframe(model)
    v = airframe.reference_airspeed_m_s if speed is None else speed
    return JsbsimAircraft(np.array([1000.0, -2000.0, course_rad, v, 0.0]),
                          JsbsimPlantParams(airframe, ORIGIN, ALTITUDE_M[model]), record_detail=True)


@pytest.mark.jsbsim
@pytest.mark.parametrize("model", sorted(AIRFRAMES))
def test_inner_loop_loads_and_trim_holds_for_10_s(model):
    fdm = load_with_inner_loop(model)
    assert fdm.get_property_manager().hasNode("formation/alt/elevator")
    aircraft = _aircraft(model)
    x0 = aircraft.state.copy()
    assert np.hypot(*(x0[:2] - [1000.0, -2000.0])) < 0.01  # placed where the scenario said
    path = aircraft.advance(np.array([x0[3], 0.0]), 10.0)
    assert path.shape == (1201, 5)
    assert np.array_equal(path[0], x0)
    detail = aircraft.last_detail
    assert np.abs(detail.altitude_m - ALTITUDE_M[model]).max() < 5.0
    assert np.abs(path[:, 3] - x0[3]).max() < 1.0
    # level, straight, east: 10 s of flight covers v * 10 s of ground
    assert path[-1, 1] - path[0, 1] == pytest.approx(10.0 * x0[3], rel=0.005)
    assert abs(path[-1, 0] - path[0, 0]) < 5.0


@pytest.fixture(scope="module")
def default_jet():
    return identify_airframe(get_airframe(DEFAULT_AIRFRAME), altitude_m=3000.0, origin=ORIGIN)


@pytest.mark.jsbsim
@pytest.mark.slow  # identify_airframe flies the step responses it fits
def test_default_jet_roll_and_airspeed_time_constants_are_in_the_band(default_jet):
    assert 0.4 <= default_jet.roll_fit.tau_s <= 0.9
    assert default_jet.roll_fit.r2 > 0.95
    assert 2.0 <= default_jet.airspeed_fit.tau_s <= 5.0
    assert default_jet.airspeed_fit.r2 > 0.9


@pytest.mark.jsbsim
@pytest.mark.parametrize("step", [10.0, -10.0])
def test_default_jet_airspeed_step_settles(step):
    aircraft = _aircraft(DEFAULT_AIRFRAME)
    v0 = aircraft.state[3]
    path = aircraft.advance(np.array([v0 + step, 0.0]), 30.0)
    t = np.arange(len(path)) / 120.0
    fraction = (path[:, 3] - v0) / step
    t63 = t[np.argmax(fraction >= 1 - math.exp(-1))]
    assert 2.0 <= t63 <= 5.0
    assert np.abs(path[-120:, 3] - (v0 + step)).max() < 0.5  # settled within 0.5 m/s after 30 s
    assert np.abs(aircraft.last_detail.altitude_m - 3000.0).max() < 15.0


@pytest.mark.jsbsim
@pytest.mark.parametrize("speed", [100.0, 150.0, 200.0])
def test_default_jet_30_deg_turn_is_coordinated_level_and_analytic(speed):
    aircraft = _aircraft(DEFAULT_AIRFRAME, speed)
    roll = math.radians(30.0)
    path = aircraft.advance(np.array([speed, roll]), 20.0)
    detail = aircraft.last_detail
    assert np.abs(detail.altitude_m - 3000.0).max() < 15.0
    assert np.degrees(np.abs(detail.sideslip_rad)).max() < 2.0
    assert np.abs(path[:, 3] - speed).max() < 2.0
    t63 = np.argmax(path[:, 4] >= (1 - math.exp(-1)) * roll) / 120.0
    assert 0.4 <= t63 <= 0.9
    # steady: the heading turns with the ground track, at the rate of the paper's eq. (2.1),
    # g tan(roll) / v, less the few per cent that the rudder's side force takes (README)
    steady = path[-600:]
    psi_rate = (steady[-1, 2] - steady[0, 2]) / (599 / 120.0)
    track = np.unwrap(np.arctan2(np.diff(steady[:, 1]), np.diff(steady[:, 0])))
    assert (track[-1] - track[0]) / (598 / 120.0) == pytest.approx(psi_rate, rel=0.005)
    expected = GRAVITY_M_S2 * math.tan(steady[:, 4].mean()) / steady[:, 3].mean()
    assert 0.94 * expected <= psi_rate <= 1.0 * expected
    assert abs(math.degrees(steady[:, 4].mean()) - 30.0) < 1.0


@pytest.mark.jsbsim
def test_heading_is_continuous_through_north():
    aircraft = _aircraft(DEFAULT_AIRFRAME, course_rad=math.radians(-20.0))
    path = aircraft.advance(np.array([150.0, math.radians(30.0)]), 15.0)
    assert np.abs(np.diff(path[:, 2])).max() < 0.01  # no 2 pi jump when crossing north
    assert path[0, 2] < 0.0 < path[-1, 2]


@pytest.mark.jsbsim
def test_roll_command_is_clamped_to_the_aircraft_limit():
    aircraft = _aircraft(DEFAULT_AIRFRAME)
    path = aircraft.advance(np.array([150.0, math.radians(80.0)]), 15.0)
    assert math.degrees(path[:, 4].max()) < get_airframe(DEFAULT_AIRFRAME).roll_max_deg + 3.0


def test_unknown_aircraft_is_refused_by_name():
    with pytest.raises(AirframeError, match="unknown aircraft 'B52'.*A4"):
        get_airframe("B52")


def test_envelope_check_names_the_aircraft_and_the_limit():
    with pytest.raises(AirframeError, match=r"jsbsim:c172x cannot fly test: airspeed 200 m/s .* maximum airspeed 58 m/s"):
        get_airframe("c172x").check_flyable(airspeed_min_m_s=100, airspeed_max_m_s=200, roll_max_rad=0.5,
                                            altitude_m=1000, what="test")
    with pytest.raises(AirframeError, match=r"roll 60 deg .* roll limit 35 deg"):
        get_airframe("A4").check_flyable(airspeed_min_m_s=100, airspeed_max_m_s=200, roll_max_rad=math.radians(60),
                                         altitude_m=3000, what="test")


def test_first_order_fit_recovers_tau_and_dead_time():
    dt = 0.05
    u = np.where(np.arange(600) * dt < 2.0, 0.0, 1.0) + np.where(np.arange(600) * dt < 15.0, 0.0, -2.0)
    y = simulate_first_order(u, 0.0, dt, 1.7, delay_steps=6)
    fit = fit_first_order(u, y, dt, max_delay_s=0.5)
    assert fit.tau_s == pytest.approx(1.7, rel=1e-3) and fit.delay_s == pytest.approx(0.3)
    assert fit.r2 > 0.9999
    no_delay = fit_first_order(u, y, dt)
    assert no_delay.delay_s == 0.0 and 1.7 < no_delay.tau_s < 2.1  # the lag absorbs the dead time
    with pytest.raises(ValueError, match="never changes"):
        fit_first_order(np.ones(50), np.ones(50), dt)


@pytest.mark.jsbsim
def test_altitude_command_is_flown_and_clamped_to_the_airframe_band():
    airframe = get_airframe("c172x")
    aircraft = JsbsimAircraft(np.array([0.0, 0.0, 0.0, 45.0, 0.0]),
                              JsbsimPlantParams(airframe, ORIGIN, airframe.altitude_max_m - 100.0), record_detail=True)
    aircraft.set_altitude(airframe.altitude_max_m + 2000.0)  # asks 2 km above what the Cessna is allowed
    aircraft.advance(np.array([45.0, 0.0]), 90.0)
    altitude = aircraft.last_detail.altitude_m
    assert altitude.max() <= airframe.altitude_max_m + 5.0
    assert abs(altitude[-1] - airframe.altitude_max_m) < 5.0  # climbed the 100 m it may, and holds there
