"""What a plant shows the outside world at one instant: the fields telemetry is made of."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AircraftSnapshot"]


@dataclass(frozen=True)
class AircraftSnapshot:
    """One aircraft's full state in SI units and the formation's NED frame."""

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
