"""The sensors behind one simulated autopilot: GPS fixes at a rate, late and noisy; noisy airspeed and attitude.

``SensorModel.observe(t_s, truth)`` turns the plant's true snapshot into what the
autopilot knows at ``t_s``:

- the GPS takes a fix every 1 / ``gps_rate_hz`` (at t = 0, 1 / rate, ...): the true position
  and velocity of that instant plus white Gaussian noise; it is delivered ``gps_lag_s`` later;
- airspeed, roll, pitch and yaw get white Gaussian noise; the autopilot keeps a few seconds
  of them, so that each fix is paired with the air data of its own instant (what an EKF's
  delayed fusion horizon does with ArduPilot's GPS_DELAY_MS);
- the navigation solution (GLOBAL_POSITION_INT's content) is the newest delivered fix
  carried forward to ``t_s`` by the air data since: the ground velocity turned by the
  heading change and changed by the airspeed change, the position moved by the mean of
  the two velocities (an inertial navigation's dead reckoning, without its smoothing).

Seeded per vehicle: a lockstep run with noise is the same run twice. With ideal
``SensorParams`` the truth passes through untouched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mission.sensors import SensorParams
from sim.snapshot import AircraftSnapshot

__all__ = ["GpsFix", "Sensed", "SensorModel", "fix_of"]


class GpsFix(NamedTuple):
    """One GPS fix: where the receiver measured the aircraft, and when (its own time, before the lag).

    A named tuple, as ``sim.snapshot.AircraftSnapshot`` (for the same reason: one a frame with ideal sensors)."""

    time_s: float
    north_m: float
    east_m: float
    altitude_m: float
    velocity_north_m_s: float
    velocity_east_m_s: float
    velocity_down_m_s: float
    airspeed_m_s: float
    """The autopilot's airspeed at the fix's instant (kept with the fix: not measured by the receiver)."""
    yaw_rad: float
    """The autopilot's heading at the fix's instant (likewise)."""
    roll_rad: float = 0.0
    """The autopilot's roll at the fix's instant (likewise; with the pitch, the wind estimate's body axes)."""
    pitch_rad: float = 0.0
    """The autopilot's pitch at the fix's instant (likewise)."""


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
        self._air: list[tuple[float, float, float]] = []
        """(time, airspeed, heading) the autopilot sensed, for the last few seconds."""

    def observe(self, t_s: float, truth: AircraftSnapshot) -> Sensed:
        """What the autopilot knows at ``t_s`` of an aircraft whose true state is ``truth``."""
        p = self.params
        if p.ideal:
            return Sensed(truth, fix_of(t_s, truth))
        noise = self._rng.normal
        att = p.attitude_noise_rad
        airspeed = max(0.0, truth.airspeed_m_s + noise(0.0, p.airspeed_noise_m_s)) if p.airspeed_noise_m_s \
            else truth.airspeed_m_s
        yaw = (truth.yaw_rad + (noise(0.0, att) if att else 0.0)) % (2.0 * math.pi)
        roll = truth.roll_rad + (noise(0.0, att) if att else 0.0)
        pitch = truth.pitch_rad + (noise(0.0, att) if att else 0.0)
        self._air = [a for a in self._air if a[0] >= t_s - 3.0] + [(t_s, airspeed, yaw, roll, pitch)]
        if p.gps_rate_hz == 0:
            self._take_fix(t_s, truth)
        else:
            period = 1.0 / p.gps_rate_hz
            while self._next_fix_s <= t_s + 1e-9:  # the fix of the instant the receiver measures; the truth between
                self._take_fix(self._next_fix_s, truth, extrapolate_from_s=t_s)  # calls is the truth of the call
                self._next_fix_s += period
        arrived = [f for due, f in self._pending if due <= t_s + 1e-9]  # any order: SIM_GPS_LAG_MS may have changed
        if arrived:
            self._pending = [(due, f) for due, f in self._pending if due > t_s + 1e-9]
            newest = max(arrived, key=lambda f: f.time_s)
            if self._fix is None or newest.time_s > self._fix.time_s:
                self._fix = newest
        fix = self._fix
        if fix is None:  # no fix yet: the autopilot knows where it started
            north, east, alt = truth.north_m, truth.east_m, truth.altitude_m
            v_n, v_e, v_d = truth.velocity_north_m_s, truth.velocity_east_m_s, truth.velocity_down_m_s
        else:
            north, east, alt, v_n, v_e, v_d = _carried_forward(fix, t_s, airspeed, yaw)
        sensed = truth._replace(
            north_m=north, east_m=east, altitude_m=alt,
            velocity_north_m_s=v_n, velocity_east_m_s=v_e, velocity_down_m_s=v_d, airspeed_m_s=airspeed,
            roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
        )
        return Sensed(sensed, fix)

    def _air_at(self, time_s: float) -> tuple[float, float, float, float]:
        """(airspeed, heading, roll, pitch) the autopilot sensed last at or before ``time_s`` (the oldest kept, if none)."""
        best = self._air[0]
        for sample in self._air:
            if sample[0] <= time_s + 1e-9:
                best = sample
        return best[1:]

    def _take_fix(self, time_s: float, truth: AircraftSnapshot, extrapolate_from_s: float | None = None) -> None:
        """Measure a fix of ``truth`` at ``time_s`` (moved back along its velocity from ``extrapolate_from_s``)."""
        p = self.params
        back = 0.0 if extrapolate_from_s is None else extrapolate_from_s - time_s
        noise = self._rng.normal
        pos, vel = p.gps_noise_m, p.gps_velocity_noise_m_s
        airspeed, yaw, roll, pitch = self._air_at(time_s)
        fix = GpsFix(
            time_s=time_s,
            north_m=truth.north_m - truth.velocity_north_m_s * back + (noise(0.0, pos) if pos else 0.0),
            east_m=truth.east_m - truth.velocity_east_m_s * back + (noise(0.0, pos) if pos else 0.0),
            altitude_m=truth.altitude_m + truth.velocity_down_m_s * back + (noise(0.0, pos) if pos else 0.0),
            velocity_north_m_s=truth.velocity_north_m_s + (noise(0.0, vel) if vel else 0.0),
            velocity_east_m_s=truth.velocity_east_m_s + (noise(0.0, vel) if vel else 0.0),
            velocity_down_m_s=truth.velocity_down_m_s + (noise(0.0, vel) if vel else 0.0),
            airspeed_m_s=airspeed, yaw_rad=yaw, roll_rad=roll, pitch_rad=pitch,
        )
        self._pending.append((time_s + p.gps_lag_s, fix))


def _carried_forward(fix: GpsFix, t_s: float, airspeed_m_s: float, yaw_rad: float) -> tuple[float, ...]:
    """(north, east, altitude, v_north, v_east, v_down) of ``fix`` carried to ``t_s`` by the air data now."""
    dt = t_s - fix.time_s
    turn = yaw_rad - fix.yaw_rad
    c, s = math.cos(turn), math.sin(turn)
    v_n = c * fix.velocity_north_m_s - s * fix.velocity_east_m_s + (airspeed_m_s - fix.airspeed_m_s) * math.cos(yaw_rad)
    v_e = s * fix.velocity_north_m_s + c * fix.velocity_east_m_s + (airspeed_m_s - fix.airspeed_m_s) * math.sin(yaw_rad)
    v_d = fix.velocity_down_m_s
    return (fix.north_m + 0.5 * (fix.velocity_north_m_s + v_n) * dt, fix.east_m + 0.5 * (fix.velocity_east_m_s + v_e) * dt,
            fix.altitude_m - v_d * dt, v_n, v_e, v_d)


def fix_of(t_s: float, truth: AircraftSnapshot) -> GpsFix:
    """The ideal receiver's fix: the truth, now."""
    return GpsFix(t_s, truth.north_m, truth.east_m, truth.altitude_m, truth.velocity_north_m_s,
                  truth.velocity_east_m_s, truth.velocity_down_m_s, truth.airspeed_m_s, truth.yaw_rad,
                  truth.roll_rad, truth.pitch_rad)
