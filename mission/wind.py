"""Wind: what a scenario asks for, the wind triangle, and an autopilot-style wind estimate.

Directions follow meteorology and ArduPilot (``SIM_WIND_DIR``, the WIND message): the
direction the wind blows *from*, degrees clockwise from north. The vector the plants and
the controller use is the velocity of the air mass in NED, the direction it blows *to*:
a 10 m/s wind from the north is ``(-10, 0)``.

The wind triangle: ground velocity = air velocity + wind, the air velocity being the
airspeed along the air-relative course psi (docs/weather.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.setting_error import SettingError, check_choice, check_non_negative

__all__ = ["TURBULENCE_SEVERITIES", "Wind", "wind_ne_from", "from_deg_of", "air_relative", "air_velocity_ne",
           "WindEstimator", "to_centimetres"]

TURBULENCE_SEVERITIES = ("none", "light", "moderate", "severe")
"""MIL-F-8785C's severities (JSBSim's milspec/Tustin turbulence), as a scenario names them."""


def wind_ne_from(speed_m_s: float, from_deg: float) -> np.ndarray:
    """The air mass's (north, east) velocity of a wind of ``speed_m_s`` blowing from ``from_deg``."""
    rad = math.radians(from_deg)
    return np.array([-speed_m_s * math.cos(rad), -speed_m_s * math.sin(rad)])


def from_deg_of(wind_ne) -> float:
    """The direction, degrees in [0, 360), that the (north, east) air velocity ``wind_ne`` blows from."""
    return math.degrees(math.atan2(-float(wind_ne[1]), -float(wind_ne[0]))) % 360.0


@dataclass(frozen=True)
class Wind:
    """The weather of a scenario (``[wind]``): a steady wind, gusts and turbulence."""

    speed_m_s: float = 0.0
    """Steady horizontal wind speed (>= 0)."""
    from_deg: float = 0.0
    """Where the steady wind blows from, degrees clockwise from north."""
    vertical_m_s: float = 0.0
    """Steady vertical wind, positive up (JSBSim only: eq. (2.1) is planar)."""
    gust_m_s: float = 0.0
    """Peak of one-minus-cosine gusts from the steady wind's direction (>= 0; JSBSim's cosine gust)."""
    gust_period_s: float = 30.0
    """A gust starts every ``gust_period_s`` (> 0)."""
    gust_duration_s: float = 6.0
    """Rise and fall of one gust (> 0, at most ``gust_period_s``)."""
    turbulence: str = "none"
    """MIL-F-8785C severity: none, light, moderate or severe (JSBSim's Tustin model, seeded)."""

    def __post_init__(self) -> None:
        for name in ("speed_m_s", "from_deg", "vertical_m_s", "gust_m_s", "gust_period_s", "gust_duration_s"):
            if not math.isfinite(getattr(self, name)):
                raise SettingError("Wind", name, getattr(self, name), "must be finite")
        check_non_negative(self, "speed_m_s", "gust_m_s")
        if not self.gust_period_s > 0:
            raise SettingError("Wind", "gust_period_s", self.gust_period_s, "must be > 0")
        if not 0 < self.gust_duration_s <= self.gust_period_s:
            raise SettingError("Wind", "gust_duration_s", self.gust_duration_s,
                               f"must lie within (0, {{0}}] = (0, {self.gust_period_s:g}] s", ("gust_period_s",))
        check_choice(self, "turbulence", TURBULENCE_SEVERITIES)

    @property
    def steady_ne(self) -> np.ndarray:
        """The steady wind's (north, east) air-mass velocity, m/s."""
        return wind_ne_from(self.speed_m_s, self.from_deg)

    @property
    def still(self) -> bool:
        """Whether the air is still: no wind, no gust, no turbulence."""
        return self.speed_m_s == 0 and self.vertical_m_s == 0 and self.gust_m_s == 0 and self.turbulence == "none"

    def gust_factor(self, t_s: float) -> float:
        """The one-minus-cosine gust's fraction of ``gust_m_s`` at ``t_s`` (0 between gusts)."""
        if self.gust_m_s == 0:
            return 0.0
        phase = t_s % self.gust_period_s
        if phase >= self.gust_duration_s:
            return 0.0
        return 0.5 * (1.0 - math.cos(2.0 * math.pi * phase / self.gust_duration_s))

    def horizontal_ne(self, t_s: float) -> np.ndarray:
        """Steady wind plus gust at ``t_s`` (no turbulence): what the kinematic plant flies."""
        gust = self.gust_m_s * self.gust_factor(t_s)
        return wind_ne_from(self.speed_m_s + gust, self.from_deg)


def to_centimetres(wind_ne) -> tuple[float, float]:
    """``wind_ne`` to 1 cm/s, as the WIND message's estimate is taken (finer means nothing; a still-air estimate
    of 1e-14 m/s reads exactly 0, which keeps still-air runs on the still-air NLP)."""
    return round(float(wind_ne[0]), 2) + 0.0, round(float(wind_ne[1]), 2) + 0.0


def air_relative(ground_ne, wind_ne) -> tuple[float, float]:
    """(course_rad, airspeed_m_s) of the air velocity ``ground_ne - wind_ne``: the wind triangle solved for the air."""
    air_n = float(ground_ne[0]) - float(wind_ne[0])
    air_e = float(ground_ne[1]) - float(wind_ne[1])
    return math.atan2(air_e, air_n), math.hypot(air_n, air_e)


def air_velocity_ne(airspeed_m_s: float, yaw_rad: float, roll_rad: float = 0.0, pitch_rad: float = 0.0,
                    down_m_s: float = 0.0) -> tuple[float, float]:
    """The horizontal air velocity of an aircraft with no sideslip, in air that does not move vertically.

    With no sideslip the air velocity lies in the body's x-z plane, at the angle of attack alpha
    from the x axis; with no vertical wind its down component is the aircraft's own
    (``down_m_s``), which fixes alpha. In a banked turn the x-z plane is tilted, so the path
    points alpha sin(roll) off the heading: the A-4 at 150 m/s in an 18 deg bank flies 0.8 deg
    off its heading with 0.07 deg of sideslip. In level flight at zero pitch (the kinematic
    plant, at any bank short of 90 deg) alpha is 0 and this is the airspeed along the heading,
    bit for bit.
    """
    c_psi, s_psi = math.cos(yaw_rad), math.sin(yaw_rad)
    c_phi, s_phi = math.cos(roll_rad), math.sin(roll_rad)
    c_th, s_th = math.cos(pitch_rad), math.sin(pitch_rad)
    x_b = (c_th * c_psi, c_th * s_psi, -s_th)
    z_b = (c_phi * s_th * c_psi + s_phi * s_psi, c_phi * s_th * s_psi - s_phi * c_psi, c_phi * c_th)
    # -s_th cos(alpha) + c_phi c_th sin(alpha) = down / airspeed: R sin(alpha + gamma) with tan(gamma) = -s_th / (c_phi c_th)
    r = math.hypot(x_b[2], z_b[2])
    ratio = 0.0 if airspeed_m_s <= 0 or r == 0 else max(-1.0, min(1.0, down_m_s / airspeed_m_s / r))
    alpha = math.asin(ratio) - math.atan2(x_b[2], z_b[2])
    c_a, s_a = math.cos(alpha), math.sin(alpha)
    return airspeed_m_s * (c_a * x_b[0] + s_a * z_b[0]), airspeed_m_s * (c_a * x_b[1] + s_a * z_b[1])


class WindEstimator:
    """An autopilot's wind estimate: ground velocity minus the air velocity with no sideslip, low-passed.

    What ArduPlane's EKF converges to when it fuses airspeed and zero sideslip, without its
    filter: each sample gives one triangle, ``wind = v_ground - air_velocity_ne(...)``; they
    are averaged with time constant ``time_constant_s``, which keeps sensor noise out and lets
    the estimate lag a change of wind. Sideslip and airspeed error go into the estimate, as
    they do on the aircraft; the angle of attack does not (taking the airspeed along the
    heading read the A-4's alpha sin(roll) in a turn as 1.9 m/s of wind).
    """

    def __init__(self, time_constant_s: float = 10.0) -> None:
        if not (math.isfinite(time_constant_s) and time_constant_s > 0):
            raise ValueError(f"WindEstimator time_constant_s must be > 0, got {time_constant_s!r}")
        self.time_constant_s = time_constant_s
        self._estimate: tuple[float, float] | None = None
        """(north, east) in Python floats: the same arithmetic as on a numpy pair, at a fraction of the cost."""
        self._last_t_s: float | None = None

    @property
    def estimate_ne(self) -> np.ndarray:
        """The (north, east) wind estimate now (zero before the first sample)."""
        return np.zeros(2) if self._estimate is None else np.array(self._estimate)

    def fuse_fix(self, fix) -> np.ndarray:
        """Take in a GPS fix once (``time_s``, velocities and the air data of its instant); returns the estimate.

        A fix already taken in (the same ``time_s``) changes nothing: fusing at the fix's own
        instant is what keeps the receiver's lag out of the estimate.
        """
        if fix is None or fix.time_s == self._last_t_s:
            return self.estimate_ne
        return self.update(fix.time_s, (fix.velocity_north_m_s, fix.velocity_east_m_s), fix.airspeed_m_s, fix.yaw_rad,
                           fix.roll_rad, fix.pitch_rad, fix.velocity_down_m_s)

    def update(self, t_s: float, ground_ne, airspeed_m_s: float, yaw_rad: float, roll_rad: float = 0.0,
               pitch_rad: float = 0.0, down_m_s: float = 0.0) -> np.ndarray:
        """Take in one sample at ``t_s`` (attitude and the vertical speed as ``air_velocity_ne`` takes them);
        returns the estimate after it. Non-finite samples are ignored."""
        if not (math.isfinite(airspeed_m_s) and math.isfinite(yaw_rad) and math.isfinite(roll_rad)
                and math.isfinite(pitch_rad) and math.isfinite(down_m_s)):
            return self.estimate_ne
        air_n, air_e = air_velocity_ne(airspeed_m_s, yaw_rad, roll_rad, pitch_rad, down_m_s)
        sample_n, sample_e = float(ground_ne[0]) - air_n, float(ground_ne[1]) - air_e
        if not (math.isfinite(sample_n) and math.isfinite(sample_e)):
            return self.estimate_ne
        if self._estimate is None or self._last_t_s is None:
            self._estimate = (sample_n, sample_e)
        else:
            dt = max(0.0, t_s - self._last_t_s)
            gain = 1.0 - math.exp(-dt / self.time_constant_s)
            north, east = self._estimate
            self._estimate = (north + gain * (sample_n - north), east + gain * (sample_e - east))
        self._last_t_s = t_s
        return self.estimate_ne
