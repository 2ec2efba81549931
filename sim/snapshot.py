"""What a plant shows the outside world at one instant: the fields telemetry is made of."""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["AircraftSnapshot"]


class AircraftSnapshot(NamedTuple):
    """One aircraft's full state in SI units and the formation's NED frame.

    Immutable, and a named tuple rather than a frozen dataclass: the bridge makes one every frame
    of every vehicle, and a frozen dataclass of 14 fields took 2.7 us to build against 0.4 us
    (``_replace`` makes a changed copy).
    """

    north_m: float
    east_m: float
    altitude_m: float
    """Above mean sea level."""
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    """True heading, wrapped to [0, 2 pi)."""
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float
    airspeed_m_s: float
    """True airspeed (the atmosphere is still)."""
    velocity_north_m_s: float
    velocity_east_m_s: float
    velocity_down_m_s: float
    throttle: float
    """0..1."""
