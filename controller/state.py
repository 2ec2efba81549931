"""The aircraft state the NMPC works from, with SI names and units.

The model of eq. (2.1) and the NLP use the 5-vector ``[north_m, east_m, psi_rad, v_m_s,
roll_rad]`` (NED, PAPER_NOTES "Frames"); :class:`VehicleState` names its entries, and
:func:`state_vector` turns either form into the float64 array the NMPC computes with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Sequence, Union

import numpy as np

__all__ = ["VehicleState", "StateLike", "state_vector"]


@dataclass(frozen=True)
class VehicleState:
    """One aircraft's state in the formation's local NED frame (the model's x of eq. 2.5)."""

    north_m: float
    """Position north of the local origin."""
    east_m: float
    """Position east of the local origin."""
    course_rad: float
    """psi: course, clockwise from north (pi/2 flies east)."""
    airspeed_m_s: float
    """v: speed along the course (> 0: the turn rate is g tan(roll) / v)."""
    roll_rad: float
    """Bank angle, positive right wing down (a right bank turns clockwise); |roll| < pi/2."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"VehicleState.{f.name} must be a finite number, got {value!r}")
        if self.airspeed_m_s <= 0:
            raise ValueError(f"VehicleState.airspeed_m_s must be > 0, got {self.airspeed_m_s!r}")
        if abs(self.roll_rad) >= math.pi / 2:
            raise ValueError(f"VehicleState.roll_rad must lie strictly between -pi/2 and pi/2, got {self.roll_rad!r}")

    def as_array(self) -> np.ndarray:
        """The model's state vector ``[north_m, east_m, psi_rad, v_m_s, roll_rad]`` (float64, shape (5,))."""
        return np.array([self.north_m, self.east_m, self.course_rad, self.airspeed_m_s, self.roll_rad], dtype=float)

    @classmethod
    def from_array(cls, x: Sequence[float]) -> VehicleState:
        """The state named from a model vector ``[north_m, east_m, psi_rad, v_m_s, roll_rad]``."""
        values = np.asarray(x, dtype=float)
        if values.shape != (5,):
            raise ValueError(f"a state vector has 5 entries [north, east, psi, v, roll], got shape {values.shape}")
        north, east, psi, v, roll = (float(value) for value in values)
        return cls(north_m=north, east_m=east, course_rad=psi, airspeed_m_s=v, roll_rad=roll)


StateLike = Union[VehicleState, Sequence[float], np.ndarray]
"""What the NMPC accepts as a state: a :class:`VehicleState` or the model's 5-vector."""


def state_vector(state: StateLike) -> np.ndarray:
    """``state`` as the model's float64 vector (not validated here: the NMPC checks shape and finiteness)."""
    if isinstance(state, VehicleState):
        return state.as_array()
    return np.asarray(state, dtype=float)
