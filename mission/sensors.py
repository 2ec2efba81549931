"""What the sensors behind an autopilot are like (``[sensors]``): GPS rate, lag and noise, airspeed and attitude noise.

The defaults are ideal sensors: every message shows the true state of its instant. The
endpoint offers the same figures as ArduPilot-style parameters (``SIM_GPS_HZ``,
``SIM_GPS_LAG_MS``, ``SIM_GPS_NOISE``, ``SIM_ARSPD_RND``; see ``bridge/parameters.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from mission.setting_error import SettingError

__all__ = ["SensorParams"]


@dataclass(frozen=True)
class SensorParams:
    """Sensor imperfections of every vehicle; all zero: ideal sensors."""

    gps_rate_hz: float = 0.0
    """GPS fixes per second (0: a fix at every message, the ideal receiver)."""
    gps_lag_s: float = 0.0
    """How late a fix arrives (the receiver's latency, ArduPilot's SIM_GPS_LAG_MS)."""
    gps_noise_m: float = 0.0
    """Standard deviation of each fix's position error, per axis (white from fix to fix)."""
    gps_velocity_noise_m_s: float = 0.0
    """Standard deviation of each fix's velocity error, per axis."""
    airspeed_noise_m_s: float = 0.0
    """Standard deviation of the airspeed sensor's error (SIM_ARSPD_RND)."""
    attitude_noise_rad: float = 0.0
    """Standard deviation of roll, pitch and yaw errors of the attitude estimate."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0):
                raise SettingError("SensorParams", f.name, value, "must be finite and >= 0")
        if self.gps_rate_hz and not 0.1 <= self.gps_rate_hz <= 100.0:
            raise SettingError("SensorParams", "gps_rate_hz", self.gps_rate_hz, "must be 0 (ideal) or within [0.1, 100] Hz")
        if self.gps_lag_s > 2.0:
            raise SettingError("SensorParams", "gps_lag_s", self.gps_lag_s, "must not exceed 2 s")
        object.__setattr__(self, "_ideal", all(getattr(self, f.name) == 0 for f in fields(self)))  # asked every frame

    @property
    def ideal(self) -> bool:
        """Whether every message shows the truth of its instant."""
        return self._ideal
