"""VehicleState: the model's 5-vector with names, units and validation."""

import math

import numpy as np
import pytest

from controller.state import VehicleState, state_vector


def test_as_array_is_the_model_order_in_float64():
    s = VehicleState(north_m=1.0, east_m=2.0, course_rad=0.3, airspeed_m_s=150.0, roll_rad=-0.1)
    x = s.as_array()
    assert x.dtype == np.float64 and x.shape == (5,)
    np.testing.assert_array_equal(x, [1.0, 2.0, 0.3, 150.0, -0.1])


def test_from_array_round_trip_is_exact():
    x = np.array([-3000.123456789, 2000.5, math.pi, 195.0, -0.4])
    s = VehicleState.from_array(x)
    assert (s.north_m, s.east_m, s.course_rad, s.airspeed_m_s, s.roll_rad) == tuple(x)
    np.testing.assert_array_equal(s.as_array(), x)
    assert VehicleState.from_array(s.as_array()) == s


def test_state_vector_takes_either_form_and_gives_the_same_numbers():
    x = [10.0, -20.0, 1.2, 140.0, 0.2]
    np.testing.assert_array_equal(state_vector(VehicleState.from_array(x)), np.asarray(x, dtype=float))
    assert state_vector(x).dtype == np.float64


def test_state_is_frozen():
    s = VehicleState(0.0, 0.0, 0.0, 150.0, 0.0)
    with pytest.raises(AttributeError):
        s.north_m = 1.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"north_m": float("nan")}, "north_m must be a finite number, got nan"),
        ({"east_m": float("inf")}, "east_m must be a finite number, got inf"),
        ({"course_rad": "east"}, "course_rad must be a finite number, got 'east'"),
        ({"roll_rad": True}, "roll_rad must be a finite number, got True"),
        ({"airspeed_m_s": 0.0}, r"airspeed_m_s must be > 0, got 0.0"),
        ({"airspeed_m_s": -150.0}, r"airspeed_m_s must be > 0, got -150.0"),
        ({"roll_rad": math.pi / 2}, r"roll_rad must lie strictly between -pi/2 and pi/2, got 1.57"),
    ],
)
def test_bad_fields_raise_value_error_naming_field_and_value(kwargs, match):
    fields = {"north_m": 0.0, "east_m": 0.0, "course_rad": 0.0, "airspeed_m_s": 150.0, "roll_rad": 0.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        VehicleState(**fields)


def test_from_array_refuses_a_wrong_shape():
    with pytest.raises(ValueError, match=r"5 entries .* got shape \(4,\)"):
        VehicleState.from_array([0.0, 0.0, 0.0, 150.0])
