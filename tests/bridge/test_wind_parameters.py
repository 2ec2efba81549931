"""SIM_WIND_SPD and SIM_WIND_DIR, ArduPilot SITL's steady-wind parameters, change the plant's wind in flight."""

import math

import numpy as np
import pytest

from bridge.tunables import tunables_for
from mission.geodetic import GeodeticOrigin
from sim.airframes import get_airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams


def _set(aircraft, name, value):
    tunable = next(t for t in tunables_for(aircraft) if t.name == name)
    tunable.write(value)
    assert tunable.read() == pytest.approx(value)


def _drift(aircraft, seconds=20.0):
    """How far the aircraft moved beyond its own air velocity in ``seconds`` of straight, wings-level flight.

    Beyond the air velocity, not beyond its old ground track: a jet that meets a new wind as a
    step weathervanes (the A-4 turns 3.8 deg into a 10 m/s crosswind) and keeps its ground
    track at first; the wind shows as the difference between the ground and the air path.
    """
    start = aircraft.state[:2].copy()
    aircraft.advance(np.array([150.0, 0.0]), seconds)
    psi = aircraft.state[2]
    return aircraft.state[:2] - start - 150.0 * seconds * np.array([math.cos(psi), math.sin(psi)])


def test_kinematic_wind_parameters_blow_the_aircraft_downwind():
    aircraft = KinematicAircraft(np.array([0.0, 0.0, math.pi / 2, 150.0, 0.0]), KinematicPlantParams(), 100.0)
    np.testing.assert_allclose(_drift(aircraft), [0.0, 0.0], atol=1e-6)
    _set(aircraft, "SIM_WIND_SPD", 10.0)
    _set(aircraft, "SIM_WIND_DIR", 0.0)  # from the north: blows south
    np.testing.assert_allclose(_drift(aircraft), [-200.0, 0.0], atol=1e-6)


@pytest.mark.jsbsim
def test_jsbsim_wind_parameters_blow_the_aircraft_downwind():
    params = JsbsimPlantParams(get_airframe("A4"), GeodeticOrigin(-35.36, 149.17, 584.0), 3000.0)
    aircraft = JsbsimAircraft(np.array([0.0, 0.0, math.pi / 2, 150.0, 0.0]), params)
    _set(aircraft, "SIM_WIND_DIR", 0.0)
    _set(aircraft, "SIM_WIND_SPD", 10.0)
    aircraft.advance(np.array([150.0, 0.0]), 10.0)  # the step in the wind settles
    drift = _drift(aircraft)
    np.testing.assert_allclose(drift, [-200.0, 0.0], atol=15.0)  # 10 m/s south for 20 s
    snap = aircraft.snapshot()
    air_n = snap.airspeed_m_s * math.cos(aircraft.state[2])
    assert snap.velocity_north_m_s - air_n == pytest.approx(-10.0, abs=0.1)  # the state is the air side again
