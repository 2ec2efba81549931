"""Both plants are a ``sim.plant.Plant``: the same calls, the same meaning, the paper's turn physics."""

import math

import numpy as np
import pytest

from mission.geodetic import GeodeticOrigin
from mission.physics import GRAVITY_M_S2
from sim.airframes import DEFAULT_AIRFRAME, get_airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams
from sim.plant import Plant
from sim.snapshot import AircraftSnapshot

ORIGIN = GeodeticOrigin(-35.363261, 149.165230, 584.0)
ALTITUDE_M = 3000.0
SPEED_M_S = 150.0
START = np.array([1000.0, -2000.0, math.pi / 2, SPEED_M_S, 0.0])
RATE_HZ = {"kinematic": 100.0, "jsbsim": 120.0}


def _make(kind: str, state: np.ndarray = START) -> Plant:
    if kind == "kinematic":
        return KinematicAircraft(state, KinematicPlantParams(), ALTITUDE_M)
    return JsbsimAircraft(state, JsbsimPlantParams(get_airframe(DEFAULT_AIRFRAME), ORIGIN, ALTITUDE_M))


@pytest.fixture(params=["kinematic", pytest.param("jsbsim", marks=pytest.mark.jsbsim)])
def kind(request):
    return request.param


def test_both_plants_satisfy_the_protocol(kind):
    plant = _make(kind)
    assert isinstance(plant, Plant)
    assert plant.kind == kind
    assert plant.state.shape == (5,) and np.allclose(plant.state[[0, 1, 3]], START[[0, 1, 3]], atol=0.01)
    assert plant.altitude_m == pytest.approx(ALTITUDE_M, abs=1.0)
    snap = plant.snapshot()
    assert isinstance(snap, AircraftSnapshot)
    assert (snap.north_m, snap.east_m) == (plant.state[0], plant.state[1])
    assert snap.yaw_rad == pytest.approx(math.pi / 2, abs=1e-3) and snap.airspeed_m_s == pytest.approx(SPEED_M_S, abs=0.1)


def test_something_else_is_not_a_plant():
    assert not isinstance(object(), Plant)
    assert not isinstance(KinematicPlantParams(), Plant)


def test_same_command_same_duration_same_coordinated_turn(kind):
    plant = _make(kind)
    before = plant.state.copy()
    roll = math.radians(30.0)
    path = plant.advance(np.array([SPEED_M_S, roll]), 20.0)
    steps = int(round(20.0 * RATE_HZ[kind]))
    assert path.shape == (steps + 1, 5)
    assert np.array_equal(path[0], before) and np.array_equal(path[-1], plant.state)
    assert plant.state[2] > before[2]  # a right bank turns clockwise in NED
    # steady (the last 5 s): the heading turns at g tan(roll) / v, the paper's eq. (2.1)
    steady = path[-int(5 * RATE_HZ[kind]):]
    psi_rate = (steady[-1, 2] - steady[0, 2]) / ((len(steady) - 1) / RATE_HZ[kind])
    expected = GRAVITY_M_S2 * math.tan(steady[:, 4].mean()) / steady[:, 3].mean()
    if kind == "kinematic":
        assert psi_rate == pytest.approx(expected, rel=1e-3)
    else:  # less the few per cent that the rudder's side force takes (README)
        assert 0.94 * expected <= psi_rate <= 1.0 * expected
    assert math.degrees(steady[:, 4].mean()) == pytest.approx(30.0, abs=1.0)


def test_positions_are_those_of_the_full_states(kind):
    full, positions = _make(kind), _make(kind)
    command = np.array([SPEED_M_S + 5.0, math.radians(-20.0)])
    path = full.advance(command, 3.0)
    ne = positions.advance_positions(command, 3.0)
    assert ne.shape == (len(path), 2)
    assert np.abs(ne - path[:, :2]).max() < 1e-6
    assert np.abs(positions.state - full.state).max() < 1e-6  # the state at the end, as after advance


def test_step_model_flies_on_under_the_held_command(kind):
    plant = _make(kind)
    plant.advance(np.array([SPEED_M_S, 0.0]), 1.0)
    before = plant.state.copy()
    steps = plant.step_model(2.0)
    assert steps == int(round(2.0 * RATE_HZ[kind]))
    assert plant.state[1] - before[1] == pytest.approx(2.0 * SPEED_M_S, rel=0.01)  # east, level, straight
    assert abs(plant.state[0] - before[0]) < 1.0


def test_both_refuse_bad_initial_states_and_altitudes_alike(kind):
    with pytest.raises(ValueError, match="5 finite numbers with v > 0"):
        _make(kind, np.array([0.0, 0.0, 0.0, -1.0, 0.0]))
    with pytest.raises(ValueError, match="altitude must be finite"):
        _make(kind).set_altitude(float("nan"))
