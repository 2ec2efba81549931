"""A tlog (MAVLink telemetry log) as ``VehicleSeries``: one per system whose autopilot sends telemetry.

Everything is timed by the vehicle's own ``time_boot_ms``, not by the tlog stamps, which a
logger writes in bursts. Messages without a time field take the last time of their vehicle;
those before its first timed message are dropped.

- states: GLOBAL_POSITION_INT (degE7, mm, cm/s; those with lat = lon = 0, sent before a GPS
  fix, are left out and counted) and ATTITUDE; the flown airspeed from VFR_HUD;
- commands: SET_ATTITUDE_TARGET roll and MAV_CMD_GUIDED_CHANGE_SPEED / DO_CHANGE_SPEED airspeed
  sent to the vehicle, else ArduPilot's own navigation: NAV_CONTROLLER_OUTPUT nav_roll (deg),
  and VFR_HUD airspeed + aspd_error (which ArduPlane sends in cm/s, not the spec's m/s);
- modes, armed state and vehicle type from HEARTBEAT; the landed state from EXTENDED_SYS_STATE;
  home from HOME_POSITION.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

from formation.logs.log_summary import FlightLog, LogError, LogSummary
from formation.logs.vehicle_series import FIXED_WING, ROTORCRAFT, UNKNOWN_VEHICLE, VTOL, VehicleSeries
from mavlink.attitude import quaternion_to_euler
from mavlink.dialect import AUTOPILOT_COMPONENT, mavlink
from mavlink.modes import FIXED_WING_AUTO_MODES, mode_name
from mavlink.tlog import TlogError, TlogStats, read_tlog

__all__ = ["TLOG_TYPES", "SPEED_COMMANDS", "COPTER_TYPES", "read_tlog_log", "is_airspeed_command", "has_gps_fix"]

TLOG_TYPES = {"HEARTBEAT", "ATTITUDE", "VFR_HUD", "NAV_CONTROLLER_OUTPUT", "SET_ATTITUDE_TARGET", "COMMAND_INT",
              "COMMAND_LONG", "GLOBAL_POSITION_INT", "SYSTEM_TIME", "HOME_POSITION", "EXTENDED_SYS_STATE"}
"""The message types read (the others are stepped over, not decoded)."""
SPEED_COMMANDS = (mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, mavlink.MAV_CMD_DO_CHANGE_SPEED)
"""The COMMAND_INT / COMMAND_LONG commands that set the airspeed."""
COPTER_TYPES = frozenset({mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_TYPE_OCTOROTOR,
                          mavlink.MAV_TYPE_TRICOPTER, mavlink.MAV_TYPE_COAXIAL, mavlink.MAV_TYPE_HELICOPTER,
                          mavlink.MAV_TYPE_DODECAROTOR, mavlink.MAV_TYPE_DECAROTOR})
"""HEARTBEAT types of rotorcraft: their logs hold no fixed-wing flight to fit or replay."""
_VTOL_TYPES = frozenset(getattr(mavlink, name) for name in dir(mavlink) if name.startswith("MAV_TYPE_VTOL_"))
_TIMED = ("ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME")


def is_airspeed_command(m) -> bool:
    """Whether a COMMAND_INT / COMMAND_LONG ``m`` sets a usable airspeed: a speed command of type airspeed, > 0 m/s."""
    return (m.command in SPEED_COMMANDS and m.param1 == mavlink.SPEED_TYPE_AIRSPEED and math.isfinite(m.param2)
            and m.param2 > 0)


def has_gps_fix(gpi) -> bool:
    """Whether a GLOBAL_POSITION_INT holds a position: before a GPS fix autopilots send lat = lon = 0."""
    return not (gpi.lat == 0 and gpi.lon == 0)


def _kind(mav_type: int) -> tuple[str, str]:
    """(kind, MAV_TYPE name) of a HEARTBEAT type."""
    entry = mavlink.enums["MAV_TYPE"].get(mav_type)
    name = entry.name if entry is not None else f"MAV_TYPE {mav_type}"
    if mav_type in COPTER_TYPES:
        return ROTORCRAFT, name
    if mav_type in _VTOL_TYPES:
        return VTOL, name
    return (FIXED_WING if mav_type == mavlink.MAV_TYPE_FIXED_WING else UNKNOWN_VEHICLE), name


class _Vehicle:
    """What is gathered for one system while the tlog is read: its series, its clock, its last airspeed."""

    def __init__(self, system_id: int) -> None:
        self.series = VehicleSeries(system_id, position_source="GLOBAL_POSITION_INT")
        self.clock_s: float | None = None
        self.last_airspeed: float | None = None
        self.sent_roll: list = []
        self.sent_airspeed: list = []
        self.nav_roll: list = []
        self.nav_airspeed: list = []

    def own(self, m, kind: str) -> None:
        """A message of the vehicle's autopilot, at its clock."""
        s, t = self.series, self.clock_s
        if kind == "HEARTBEAT" and m.type != mavlink.MAV_TYPE_GCS:
            s.modes.append((t, mode_name(m.custom_mode), m.custom_mode in FIXED_WING_AUTO_MODES))
            s.armed.append((t, bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)))
            if s.kind == UNKNOWN_VEHICLE:
                s.kind, s.kind_detail = _kind(m.type)
        elif kind == "ATTITUDE":
            s.attitude.append((t, m.roll, m.pitch, m.yaw))
        elif kind == "GLOBAL_POSITION_INT":
            if not has_gps_fix(m):  # no position yet (these lay 3.9e6 m away)
                s.no_fix += 1
                return
            s.position.append((t, m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3))
            s.velocity.append((t, m.vx * 0.01, m.vy * 0.01))
        elif kind == "VFR_HUD":
            s.airspeed.append((t, m.airspeed))
            self.last_airspeed = m.airspeed
        elif kind == "NAV_CONTROLLER_OUTPUT":
            self.nav_roll.append((t, math.radians(m.nav_roll)))
            if self.last_airspeed is not None:  # ArduPlane: aspd_error in cm/s (GCS_Mavlink.cpp: airspeed_error * 100)
                self.nav_airspeed.append((t, self.last_airspeed + 0.01 * m.aspd_error))
        elif kind == "EXTENDED_SYS_STATE" and m.landed_state != mavlink.MAV_LANDED_STATE_UNDEFINED:
            s.landed.append((t, m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND))
        elif kind == "HOME_POSITION":
            s.home = (m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3)

    def received(self, m, kind: str) -> None:
        """A message sent to the vehicle by another component (its companion computer or a ground station)."""
        if kind == "SET_ATTITUDE_TARGET":
            self.sent_roll.append((m.time_boot_ms / 1000.0, quaternion_to_euler(m.q)[0]))
        elif kind in ("COMMAND_INT", "COMMAND_LONG") and is_airspeed_command(m) and self.clock_s is not None:
            self.sent_airspeed.append((self.clock_s, float(m.param2)))

    def finish(self) -> VehicleSeries:
        """The series, with the commands sent to the vehicle preferred over its own navigation's."""
        s = self.series
        if self.sent_roll:
            s.roll_command, s.roll_command_source = self.sent_roll, "SET_ATTITUDE_TARGET"
        elif self.nav_roll:
            s.roll_command, s.roll_command_source = self.nav_roll, "NAV_CONTROLLER_OUTPUT.nav_roll"
        if self.sent_airspeed:
            s.airspeed_command, s.airspeed_command_source = self.sent_airspeed, "MAV_CMD_GUIDED_CHANGE_SPEED"
        elif self.nav_airspeed:
            s.airspeed_command = self.nav_airspeed
            s.airspeed_command_source = "VFR_HUD.airspeed + NAV_CONTROLLER_OUTPUT.aspd_error"
        return s.sort()


def _summary(path: Path, stats: TlogStats, kinds: Counter) -> LogSummary:
    """The LogSummary of a tlog from the reader's counts."""
    systems = ", ".join(f"{s}:{c} ({n})" for (s, c), n in sorted(stats.systems.items())) or "none"
    counts = {"decoded": stats.decoded, "unknown_ids": stats.unknown_ids, "bad_crc": stats.bad_crc,
              "skipped_bytes": stats.skipped_bytes, "truncated_tail_bytes": stats.truncated_tail_bytes}
    return LogSummary(str(path), "tlog", messages=stats.decoded, kinds=len(kinds),
                      detail=f"{stats.mavlink1} MAVLink 1, {stats.mavlink2} MAVLink 2", skipped=stats.skipped(),
                      systems=systems, counts=counts)


def read_tlog_log(path: Path) -> FlightLog:
    """Every vehicle of the tlog ``path`` (a system whose autopilot sends telemetry) and the log's summary.

    Raises LogError for a file that cannot be read or holds no MAVLink.
    """
    try:
        records, stats = read_tlog(path, TLOG_TYPES)
    except TlogError as exc:
        raise LogError(str(exc)) from None
    vehicles: dict[int, _Vehicle] = {}
    kinds: Counter = Counter()
    for r in records:
        m = r.message
        kind, src, comp = m.get_type(), m.get_srcSystem(), m.get_srcComponent()
        kinds[kind] += 1
        if comp == AUTOPILOT_COMPONENT:
            if kind == "HEARTBEAT" and m.type == mavlink.MAV_TYPE_GCS:
                continue
            v = vehicles.setdefault(src, _Vehicle(src))
            if kind in _TIMED:
                v.clock_s = m.time_boot_ms / 1000.0
            if v.clock_s is not None:
                v.own(m, kind)
        elif getattr(m, "target_system", 0):
            vehicles.setdefault(m.target_system, _Vehicle(m.target_system)).received(m, kind)
    series = {s: v.finish() for s, v in sorted(vehicles.items())}
    series = {s: v for s, v in series.items() if v.position or v.attitude}
    return FlightLog(series, _summary(path, stats, kinds))
