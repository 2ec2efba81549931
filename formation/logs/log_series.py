"""One vehicle's flight in a tlog, as time series on the vehicle's own clock.

``identify`` and ``resim`` both read a log this way. Everything is timed by the vehicle's
``time_boot_ms``, not by the tlog stamps, which a logger writes in bursts. Messages without
a time field take the last vehicle time seen.

The series:
- the modes (HEARTBEAT custom_mode);
- the flown roll (ATTITUDE) and airspeed (VFR_HUD);
- GLOBAL_POSITION_INT and ATTITUDE themselves, for states;
- the commands. Those sent to the vehicle are SET_ATTITUDE_TARGET roll, and
  MAV_CMD_GUIDED_CHANGE_SPEED / DO_CHANGE_SPEED airspeed. ArduPilot's own navigation is
  NAV_CONTROLLER_OUTPUT: nav_roll, and airspeed + aspd_error, which ArduPlane sends in cm/s.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from pathlib import Path

from mavlink.attitude import quaternion_to_euler
from mavlink.dialect import AUTOPILOT_COMPONENT, mavlink
from mavlink.tlog import read_tlog

__all__ = ["LOG_TYPES", "SPEED_COMMANDS", "COPTER_TYPES", "AIRBORNE_AIRSPEED_M_S", "FlightSeries", "read_flight",
           "is_airspeed_command", "not_a_fixed_wing", "has_gps_fix"]

LOG_TYPES = {"HEARTBEAT", "ATTITUDE", "VFR_HUD", "NAV_CONTROLLER_OUTPUT", "SET_ATTITUDE_TARGET", "COMMAND_INT",
             "COMMAND_LONG", "GLOBAL_POSITION_INT", "SYSTEM_TIME"}
"""The message types ``read_flight`` reads (the others are not decoded)."""
SPEED_COMMANDS = (mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, mavlink.MAV_CMD_DO_CHANGE_SPEED)
"""The COMMAND_INT / COMMAND_LONG commands that set the airspeed."""
_TIMED = ("ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME")
COPTER_TYPES = {mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_TYPE_OCTOROTOR,
                mavlink.MAV_TYPE_TRICOPTER, mavlink.MAV_TYPE_COAXIAL, mavlink.MAV_TYPE_HELICOPTER,
                mavlink.MAV_TYPE_DODECAROTOR, mavlink.MAV_TYPE_DECAROTOR}
"""HEARTBEAT types of rotorcraft: their logs hold no fixed-wing flight to fit or replay."""
AIRBORNE_AIRSPEED_M_S = 8.0
"""Below this airspeed an aircraft is taken to be on the ground (a parked ArduPlane reads 0-1.3 m/s)."""


def is_airspeed_command(m) -> bool:
    """Whether a COMMAND_INT / COMMAND_LONG ``m`` sets a usable airspeed: a speed command of type airspeed, > 0 m/s."""
    return (m.command in SPEED_COMMANDS and m.param1 == mavlink.SPEED_TYPE_AIRSPEED and math.isfinite(m.param2)
            and m.param2 > 0)


@dataclass
class FlightSeries:
    """(time_s, value) lists of one vehicle; time_s is its time_boot_ms in seconds."""

    system_id: int
    summary: str
    """``TlogStats.summary()`` of the log."""
    modes: list = field(default_factory=list)
    """HEARTBEAT.custom_mode (ArduPlane's mode number)."""
    roll: list = field(default_factory=list)
    """ATTITUDE.roll, rad."""
    airspeed: list = field(default_factory=list)
    """VFR_HUD.airspeed, m/s."""
    gpi: list = field(default_factory=list)
    """GLOBAL_POSITION_INT messages."""
    attitude: list = field(default_factory=list)
    """ATTITUDE messages."""
    nav_roll: list = field(default_factory=list)
    """NAV_CONTROLLER_OUTPUT.nav_roll, rad: the roll ArduPilot's own navigation asked for."""
    nav_airspeed: list = field(default_factory=list)
    """VFR_HUD.airspeed + NAV_CONTROLLER_OUTPUT.aspd_error (cm/s), m/s: the airspeed it asked for."""
    cmd_roll: list = field(default_factory=list)
    """Roll of the SET_ATTITUDE_TARGET sent to the vehicle, rad; timed by the message's own time_boot_ms."""
    cmd_airspeed: list = field(default_factory=list)
    """Airspeed of the speed commands sent to the vehicle, m/s."""
    vehicle_type: int | None = None
    """HEARTBEAT.type of the vehicle (MAV_TYPE), from its first HEARTBEAT."""
    armed: list = field(default_factory=list)
    """(time_s, armed) from HEARTBEAT.base_mode's safety-armed flag."""

    def airborne(self, t_s: float) -> bool:
        """Whether the vehicle was flying at ``t_s``: armed (when the log says) and at an airspeed above
        ``AIRBORNE_AIRSPEED_M_S`` (the VFR_HUD before ``t_s``)."""
        return _last_before(self.armed, t_s, True) and _last_before(self.airspeed, t_s, 0.0) >= AIRBORNE_AIRSPEED_M_S

    def roll_command(self) -> tuple[list, str]:
        """The commanded roll and where it came from: what was sent to the vehicle, else its own navigation."""
        if self.cmd_roll:
            return self.cmd_roll, "SET_ATTITUDE_TARGET"
        return self.nav_roll, "NAV_CONTROLLER_OUTPUT.nav_roll"

    def airspeed_command(self) -> tuple[list, str]:
        """The commanded airspeed and where it came from: what was sent to the vehicle, else its own navigation."""
        if self.cmd_airspeed:
            return self.cmd_airspeed, "MAV_CMD_GUIDED_CHANGE_SPEED"
        return self.nav_airspeed, "VFR_HUD.airspeed + NAV_CONTROLLER_OUTPUT.aspd_error"


def _last_before(series: list, t_s: float, default):
    """The value of the last (time, value) at or before ``t_s`` (``default`` if none; series in time order)."""
    i = bisect.bisect_right(series, t_s, key=lambda sample: sample[0])
    return series[i - 1][1] if i else default


def has_gps_fix(gpi) -> bool:
    """Whether a GLOBAL_POSITION_INT holds a position: before a GPS fix autopilots send lat = lon = 0."""
    return not (gpi.lat == 0 and gpi.lon == 0)


def not_a_fixed_wing(flight: FlightSeries) -> str | None:
    """Why ``flight`` is no fixed-wing flight (a copter), or None."""
    if flight.vehicle_type in COPTER_TYPES:
        name = mavlink.enums["MAV_TYPE"][flight.vehicle_type].name
        return f"system {flight.system_id} is a rotorcraft ({name}): the formation model is a fixed-wing aircraft's"
    return None


def read_flight(path: Path, system_id: int | None = None) -> FlightSeries:
    """The series of ``system_id`` (default: the first autopilot that sends ATTITUDE).

    Messages before the vehicle's first timed message are dropped. Raises TlogError for a file
    without MAVLink, ValueError for a log without ATTITUDE from any autopilot.
    """
    records, stats = read_tlog(path, LOG_TYPES)
    if system_id is None:
        system_id = next((r.message.get_srcSystem() for r in records if r.message.get_srcComponent() == AUTOPILOT_COMPONENT
                          and r.message.get_type() == "ATTITUDE"), None)
        if system_id is None:
            raise ValueError(f"{path}: no ATTITUDE from any autopilot: no flight in this log")
    out = FlightSeries(system_id, stats.summary())
    clock = None
    last_airspeed = None
    for r in records:
        m = r.message
        kind, src, comp = m.get_type(), m.get_srcSystem(), m.get_srcComponent()
        own = src == system_id and comp == AUTOPILOT_COMPONENT
        if own and kind in _TIMED:
            clock = m.time_boot_ms * 1e-3
        if clock is None:
            continue
        if own:
            if kind == "HEARTBEAT" and m.type != mavlink.MAV_TYPE_GCS:
                out.modes.append((clock, m.custom_mode))
                out.armed.append((clock, bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)))
                if out.vehicle_type is None:
                    out.vehicle_type = m.type
            elif kind == "ATTITUDE":
                out.roll.append((clock, m.roll))
                out.attitude.append((clock, m))
            elif kind == "GLOBAL_POSITION_INT" and has_gps_fix(m):
                out.gpi.append((clock, m))
            elif kind == "VFR_HUD":
                out.airspeed.append((clock, m.airspeed))
                last_airspeed = m.airspeed
            elif kind == "NAV_CONTROLLER_OUTPUT":
                out.nav_roll.append((clock, math.radians(m.nav_roll)))
                if last_airspeed is not None:
                    out.nav_airspeed.append((clock, last_airspeed + 0.01 * m.aspd_error))
        elif comp != AUTOPILOT_COMPONENT and getattr(m, "target_system", None) == system_id:
            if kind == "SET_ATTITUDE_TARGET":
                out.cmd_roll.append((m.time_boot_ms * 1e-3, quaternion_to_euler(m.q)[0]))
            elif kind in ("COMMAND_INT", "COMMAND_LONG") and is_airspeed_command(m):
                out.cmd_airspeed.append((clock, float(m.param2)))
    return out
