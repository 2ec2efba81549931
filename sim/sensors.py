"""The sensors behind one simulated autopilot: GPS fixes at a rate, late and noisy; noisy airspeed and attitude.

``SensorModel.observe(t_s, truth)`` turns the plant's true snapshot into what the
autopilot knows at ``t_s``:

- the GPS takes a fix every 1 / ``gps_rate_hz`` (at t = 0, 1 / rate, ...): the true position
  and velocity of that instant plus white Gaussian noise; it is delivered ``gps_lag_s`` later;
- the navigation solution (GLOBAL_POSITION_INT's content) is the newest delivered fix,
  dead-reckoned to ``t_s`` with the fix's own velocity: what an EKF that knows the receiver's
  delay (ArduPilot's GPS_DELAY_MS) makes of it, without its inertial smoothing;
- airspeed, roll, pitch and yaw get white Gaussian noise.

Seeded per vehicle: a lockstep run with noise is the same run twice. With ideal
``SensorParams`` the truth passes through untouched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mission.sensors import SensorParams
from sim.snapshot import AircraftSnapshot

__all__ = ["GpsFix", "Sensed", "SensorModel"]


@dataclass(frozen=True)
class GpsFix:
    """One GPS fix: where the receiver measured the aircraft, and when (its own time, before the lag)."""

    time_s: float
    north_m: float
    east_m: float
    altitude_m: float
    velocity_north_m_s: float
    velocity_east_m_s: float
    velocity_down_m_s: float


@dataclass(frozen=True)
class Sensed:
    """What the autopilot knows at one instant: its navigation solution and the newest raw fix."""

    snapshot: AircraftSnapshot
    """The navigation solution: the fix dead-reckoned to now, the noisy airspeed and attitude."""
    fix: GpsFix | None
    """The newest delivered GPS fix (GPS_RAW_INT), None before the first arrives."""


class SensorModel:
    """One vehicle's sensors (see the module's doc); ``observe`` must be called with non-decreasing times."""

    def __init__(self, params: SensorParams, seed: int) -> None:
        self.params = params
        self._rng = np.random.default_rng(seed)
        self._pending: list[tuple[float, GpsFix]] = []
        """Fixes taken and not yet delivered: (delivery time, fix)."""
        self._fix: GpsFix | None = None
        self._next_fix_s = 0.0

    def observe(self, t_s: float, truth: AircraftSnapshot) -> Sensed:
        """What the autopilot knows at ``t_s`` of an aircraft whose true state is ``truth``."""
        p = self.params
        if p.ideal:
            return Sensed(truth, _fix_of(t_s, truth))
        if p.gps_rate_hz == 0:
            self._take_fix(t_s, truth)
        else:
            period = 1.0 / p.gps_rate_hz
            while self._next_fix_s <= t_s + 1e-9:  # the fix of the instant the receiver measures; the truth between
                self._take_fix(self._next_fix_s, truth, extrapolate_from_s=t_s)  # calls is the truth of the call
                self._next_fix_s += period
        while self._pending and self._pending[0][0] <= t_s + 1e-9:
            self._fix = self._pending.pop(0)[1]
        fix = self._fix
        noise = self._rng.normal
        if fix is None:  # no fix yet: the autopilot knows where it started
            north, east, alt = truth.north_m, truth.east_m, truth.altitude_m
            v_n, v_e, v_d = truth.velocity_north_m_s, truth.velocity_east_m_s, truth.velocity_down_m_s
        else:
            dt = t_s - fix.time_s
            v_n, v_e, v_d = fix.velocity_north_m_s, fix.velocity_east_m_s, fix.velocity_down_m_s
            north, east, alt = fix.north_m + v_n * dt, fix.east_m + v_e * dt, fix.altitude_m - v_d * dt
        att = p.attitude_noise_rad
        sensed = replace(
            truth, north_m=north, east_m=east, altitude_m=alt,
            velocity_north_m_s=v_n, velocity_east_m_s=v_e, velocity_down_m_s=v_d,
            airspeed_m_s=max(0.0, truth.airspeed_m_s + noise(0.0, p.airspeed_noise_m_s)) if p.airspeed_noise_m_s
            else truth.airspeed_m_s,
            roll_rad=truth.roll_rad + (noise(0.0, att) if att else 0.0),
            pitch_rad=truth.pitch_rad + (noise(0.0, att) if att else 0.0),
            yaw_rad=(truth.yaw_rad + (noise(0.0, att) if att else 0.0)) % (2.0 * math.pi),
        )
        return Sensed(sensed, fix)

    def _take_fix(self, time_s: float, truth: AircraftSnapshot, extrapolate_from_s: float | None = None) -> None:
        """Measure a fix of ``truth`` at ``time_s`` (moved back along its velocity from ``extrapolate_from_s``)."""
        p = self.params
        back = 0.0 if extrapolate_from_s is None else extrapolate_from_s - time_s
        noise = self._rng.normal
        pos, vel = p.gps_noise_m, p.gps_velocity_noise_m_s
        fix = GpsFix(
            time_s=time_s,
            north_m=truth.north_m - truth.velocity_north_m_s * back + (noise(0.0, pos) if pos else 0.0),
            east_m=truth.east_m - truth.velocity_east_m_s * back + (noise(0.0, pos) if pos else 0.0),
            altitude_m=truth.altitude_m + truth.velocity_down_m_s * back + (noise(0.0, pos) if pos else 0.0),
            velocity_north_m_s=truth.velocity_north_m_s + (noise(0.0, vel) if vel else 0.0),
            velocity_east_m_s=truth.velocity_east_m_s + (noise(0.0, vel) if vel else 0.0),
            velocity_down_m_s=truth.velocity_down_m_s + (noise(0.0, vel) if vel else 0.0),
        )
        self._pending.append((time_s + p.gps_lag_s, fix))


def _fix_of(t_s: float, truth: AircraftSnapshot) -> GpsFix:
    """The ideal receiver's fix: the truth, now."""
    return GpsFix(t_s, truth.north_m, truth.east_m, truth.altitude_m, truth.velocity_north_m_s,
                  truth.velocity_east_m_s, truth.velocity_down_m_s)
