"""The vehicle's telemetry as the model's state: GLOBAL_POSITION_INT and ATTITUDE paired by time, then converted.

An agent (``agent.client``) and the MAVLink runner reading the tlogs (``formation.run.over_mavlink``)
build the state the same way, in the formation's common frame.
"""

from __future__ import annotations

import math

import numpy as np

from mission.geodetic import GeodeticOrigin, ned_from_geodetic
from mission.physics import nearest_angle
from mission.wind import air_relative

__all__ = ["PAIR_TOLERANCE_MS", "state_from_telemetry", "TelemetryPairs"]


def state_from_telemetry(origin: GeodeticOrigin, gpi, attitude, previous_psi: float | None,
                         wind_ne: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """[north, east, psi, v, roll] from GLOBAL_POSITION_INT and ATTITUDE of the same instant, in the wind ``wind_ne``.

    psi and v are those of the air velocity, GLOBAL_POSITION_INT's velocity minus the wind (the
    wind triangle the model flies; in still air the course and speed over ground). The
    direction of motion, not the heading (ATTITUDE.yaw): in a banked turn they differ by the
    angle of attack seen in the bank, alpha sin(roll), and the sideslip (the JSBSim A-4's path
    is about 0.8 deg off its heading in a 17-18 deg banked turn, its sideslip 0.07 deg; using
    the heading put every aircraft 15-17 m outside its slot). Below 1 m/s, where the course means nothing, the heading. psi
    is made continuous with ``previous_psi`` (no 2 pi jumps).
    """
    north, east, _ = ned_from_geodetic(origin, gpi.lat * 1e-7, gpi.lon * 1e-7, gpi.alt * 1e-3)
    if wind_ne[0] == 0 and wind_ne[1] == 0:
        moving = math.hypot(gpi.vx, gpi.vy) >= 100
        psi = math.atan2(gpi.vy, gpi.vx) if moving else float(attitude.yaw)
        speed = math.hypot(gpi.vx, gpi.vy) * 0.01
    else:
        course, speed = air_relative((gpi.vx * 0.01, gpi.vy * 0.01), wind_ne)
        psi = course if speed >= 1.0 else float(attitude.yaw)
    if previous_psi is not None:
        psi = nearest_angle(psi, previous_psi)
    return np.array([float(north), float(east), psi, speed, float(attitude.roll)])


PAIR_TOLERANCE_MS = 100
"""GLOBAL_POSITION_INT and ATTITUDE closer than this in time_boot_ms are one state (the project's
bridge stamps them alike; ArduPlane sends them a few ms apart)."""


def _pair(gpi: dict, att: dict) -> tuple[int, int] | None:
    """(GLOBAL_POSITION_INT ms, ATTITUDE ms) of the newest position with an attitude close enough."""
    for g_ms in sorted(gpi, reverse=True):
        near = [a for a in att if abs(a - g_ms) <= PAIR_TOLERANCE_MS]
        if near:
            return g_ms, min(near, key=lambda a: abs(a - g_ms))
    return None


class TelemetryPairs:
    """GLOBAL_POSITION_INT and ATTITUDE by ``time_boot_ms``, kept until they pair into one state."""

    def __init__(self) -> None:
        self.gpi: dict = {}
        self.att: dict = {}

    def keep(self, msg) -> None:
        """Keep ``msg`` if it is a GLOBAL_POSITION_INT or an ATTITUDE (None and anything else: ignored)."""
        if msg is not None and msg.get_type() == "GLOBAL_POSITION_INT":
            self.gpi[msg.time_boot_ms] = msg
        elif msg is not None and msg.get_type() == "ATTITUDE":
            self.att[msg.time_boot_ms] = msg

    def take_pair(self):
        """(time_boot_ms, GLOBAL_POSITION_INT, ATTITUDE) of the newest pair, dropping it and everything older; or None."""
        pair = _pair(self.gpi, self.att)
        if pair is None:
            return None
        t_ms, a_ms = pair
        g, a = self.gpi.pop(t_ms), self.att.pop(a_ms)
        for old in [k for k in self.gpi if k < t_ms]:
            del self.gpi[old]
        for old in [k for k in self.att if k < a_ms]:
            del self.att[old]
        return t_ms, g, a
