"""A PX4 ULog (``.ulg``) as one ``VehicleSeries``, read with pyulog.

Time is each topic's ``timestamp`` (microseconds since PX4 booted). PX4 logs SI units, angles in
radians, latitude and longitude in degrees, and attitudes as unit quaternions [w, x, y, z]
(body to NED).

- states: vehicle_global_position (lat, lon in deg, alt in m AMSL), else vehicle_local_position
  (x, y, z in m from its reference ref_lat, ref_lon, ref_alt); velocity over ground from
  vehicle_local_position (vx, vy, NED m/s), else vehicle_global_position (vel_n, vel_e);
  attitude from vehicle_attitude.q; airspeed from airspeed_validated.true_airspeed_m_s;
- commands: roll from vehicle_attitude_setpoint (roll_body, or its quaternion q_d); airspeed
  from tecs_status (airspeed_sp, or true_airspeed_sp in later PX4);
- vehicle_status: vehicle type (rotary or fixed wing), is_vtol, nav state (the modes; automatic
  fixed-wing flight is a mission, loiter, RTL, takeoff, orbit or offboard flown as a fixed wing),
  arming state; vehicle_land_detected.landed; home_position; the system id from
  vehicle_status.system_id, else parameter MAV_SYS_ID.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from formation.logs.log_summary import FlightLog, LogError, LogSummary
from formation.logs.vehicle_series import FIXED_WING, ROTORCRAFT, UNKNOWN_VEHICLE, VTOL, VehicleSeries, finite_rows
from mission.geodetic import GeodeticOrigin, geodetic_from_ned

__all__ = ["ULOG_MAGIC", "NAV_STATES", "read_ulog_log"]

ULOG_MAGIC = b"ULog\x01\x12\x35"
"""The first seven bytes of a ULog file (a version byte and the start time follow)."""
NAV_STATES = {0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO_MISSION", 4: "AUTO_LOITER", 5: "AUTO_RTL",
              7: "AUTO_RTGS", 8: "AUTO_LANDENGFAIL", 9: "AUTO_LANDGPSFAIL", 10: "ACRO", 12: "DESCEND",
              13: "TERMINATION", 14: "OFFBOARD", 15: "STAB", 16: "RATTITUDE", 17: "AUTO_TAKEOFF", 18: "AUTO_LAND",
              19: "AUTO_FOLLOW_TARGET", 20: "AUTO_PRECLAND", 21: "ORBIT", 22: "AUTO_VTOL_TAKEOFF"}
"""PX4's vehicle_status.nav_state names."""
_AUTOMATIC_NAV_STATES = {3, 4, 5, 14, 17, 21}
_ROTARY_WING, _FIXED_WING = 1, 2
_ARMED = 2
_GPS_3D_FIX = 3


def _topic(ulog, name: str) -> dict | None:
    """The data of the first instance of topic ``name`` (field -> array), or None if not logged."""
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0 and len(d.data.get("timestamp", ())):
            return d.data
    return None


def _euler(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(roll, pitch, yaw) rad of unit quaternions ``q`` (N, 4) [w, x, y, z], aerospace ZYX order."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def _time(data: dict) -> np.ndarray:
    """A topic's timestamps (us) in seconds."""
    return data["timestamp"].astype(float) / 1e6


def _local_to_geodetic(local: dict, t: np.ndarray, referenced: np.ndarray) -> list:
    """(t, lat_deg, lon_deg, alt_m) of the local positions that have a reference, each about its own reference."""
    refs = np.column_stack([local["ref_lat"], local["ref_lon"], local["ref_alt"]]).astype(float)
    lat, lon, alt = (np.full(len(t), np.nan) for _ in range(3))
    for ref in np.unique(refs[referenced], axis=0):
        rows = referenced & (refs == ref).all(axis=1)
        origin = GeodeticOrigin(float(ref[0]), float(ref[1]), float(ref[2]))
        lat[rows], lon[rows], alt[rows] = geodetic_from_ned(origin, local["x"][rows], local["y"][rows], local["z"][rows])
    return finite_rows(t[referenced], lat[referenced], lon[referenced], alt[referenced])


def _gps_receiver(ulog) -> tuple[list, list]:
    """(positions, velocities) of the GPS receiver with a 3D fix: vehicle_gps_position (degE7, mm) or sensor_gps."""
    for name in ("vehicle_gps_position", "sensor_gps"):
        gps = _topic(ulog, name)
        if gps is None:
            continue
        fixed = gps["fix_type"] >= _GPS_3D_FIX
        t = _time(gps)[fixed]
        if "latitude_deg" in gps:
            lat, lon, alt = gps["latitude_deg"][fixed], gps["longitude_deg"][fixed], gps["altitude_msl_m"][fixed]
        else:
            lat, lon, alt = gps["lat"][fixed] * 1e-7, gps["lon"][fixed] * 1e-7, gps["alt"][fixed] * 1e-3
        return finite_rows(t, lat, lon, alt), finite_rows(t, gps["vel_n_m_s"][fixed], gps["vel_e_m_s"][fixed])
    return [], []


def _positions(ulog, s: VehicleSeries) -> str:
    """Positions and velocities, each from the best topic the log has; returns where the positions came from."""
    glob, local = _topic(ulog, "vehicle_global_position"), _topic(ulog, "vehicle_local_position")
    gps_position, gps_velocity = _gps_receiver(ulog)
    source = "none"
    if glob is not None:
        fixed = ~((glob["lat"] == 0) & (glob["lon"] == 0))
        s.no_fix += int((~fixed).sum())
        s.position = finite_rows(_time(glob)[fixed], glob["lat"][fixed], glob["lon"][fixed], glob["alt"][fixed])
        source = "vehicle_global_position"
    if local is not None:
        t = _time(local)
        valid = local["v_xy_valid"] > 0 if "v_xy_valid" in local else np.ones(len(t), dtype=bool)
        s.velocity = finite_rows(t[valid], local["vx"][valid], local["vy"][valid])
        reference = next((local[f] for f in ("ref_timestamp", "xy_global") if f in local), np.zeros(len(t)))
        referenced = reference > 0
        if not s.position and referenced.any():
            s.position = _local_to_geodetic(local, t, referenced)
            source = "vehicle_local_position about its reference"
    if not s.velocity and glob is not None and "vel_n" in glob:
        s.velocity = finite_rows(_time(glob), glob["vel_n"], glob["vel_e"])
    if not s.position and gps_position:
        s.position, source = gps_position, "the GPS receiver (no estimated global position)"
    if not s.velocity:
        s.velocity = gps_velocity
    return source


def _attitudes_and_commands(ulog, s: VehicleSeries) -> None:
    """Attitude, airspeed, and the roll and airspeed set points."""
    att = _topic(ulog, "vehicle_attitude")
    if att is not None:
        q = np.column_stack([att[f"q[{i}]"] for i in range(4)]).astype(float)
        with np.errstate(over="ignore", invalid="ignore"):
            unit = np.abs(np.linalg.norm(q, axis=1) - 1.0) < 0.01  # a damaged record is no rotation
        roll, pitch, yaw = _euler(q[unit])
        s.attitude = finite_rows(_time(att)[unit], roll, pitch, yaw)
    airspeed = _topic(ulog, "airspeed_validated")
    if airspeed is not None:
        s.airspeed = finite_rows(_time(airspeed), airspeed["true_airspeed_m_s"])
    setpoint = _topic(ulog, "vehicle_attitude_setpoint")
    if setpoint is not None:
        if "roll_body" in setpoint:
            s.roll_command, s.roll_command_source = finite_rows(_time(setpoint), setpoint["roll_body"]), \
                "vehicle_attitude_setpoint.roll_body"
        else:
            roll_sp = _euler(np.column_stack([setpoint[f"q_d[{i}]"] for i in range(4)]))[0]
            s.roll_command, s.roll_command_source = finite_rows(_time(setpoint), roll_sp), "vehicle_attitude_setpoint.q_d"
    tecs = _topic(ulog, "tecs_status")
    if tecs is not None:
        field = next((f for f in ("airspeed_sp", "true_airspeed_sp") if f in tecs), None)
        if field is not None:
            s.airspeed_command, s.airspeed_command_source = finite_rows(_time(tecs), tecs[field]), f"tecs_status.{field}"


def _status(ulog, s: VehicleSeries) -> int | None:
    """Modes, arming, kind and landed state from vehicle_status and vehicle_land_detected; its system id if logged."""
    status = _topic(ulog, "vehicle_status")
    system_id = None
    if status is not None:
        t = _time(status)
        vtol = bool(np.any(status["is_vtol"])) if "is_vtol" in status else False
        types = status["vehicle_type"].astype(int)
        previous = None
        for k in range(len(t)):
            nav, vtype = int(status["nav_state"][k]), int(types[k])
            s.armed.append((float(t[k]), int(status["arming_state"][k]) == _ARMED))
            if (nav, vtype) != previous:
                name = NAV_STATES.get(nav, f"NAV_STATE{nav}") + (" (hover)" if vtol and vtype == _ROTARY_WING else "")
                s.modes.append((float(t[k]), name, vtype == _FIXED_WING and nav in _AUTOMATIC_NAV_STATES))
                previous = (nav, vtype)
        s.kind = VTOL if vtol else {_ROTARY_WING: ROTORCRAFT, _FIXED_WING: FIXED_WING}.get(int(types[0]), UNKNOWN_VEHICLE)
        s.kind_detail = f"vehicle_type {int(types[0])}{', is_vtol' if vtol else ''}"
        if "system_id" in status and int(status["system_id"][0]) > 0:
            system_id = int(status["system_id"][0])
    landed = _topic(ulog, "vehicle_land_detected")
    if landed is not None:
        s.landed = [(t, bool(v)) for t, v in zip(_time(landed).tolist(), landed["landed"].tolist())]
    home = _topic(ulog, "home_position")
    if home is not None and math.isfinite(float(home["lat"][-1])):
        s.home = (float(home["lat"][-1]), float(home["lon"][-1]), float(home["alt"][-1]))
    return system_id


def _load(path: Path):
    """pyulog's ULog of ``path``; LogError for a file it cannot parse."""
    from pyulog import ULog

    try:
        return ULog(str(path))
    except Exception as exc:  # pyulog raises whatever a damaged file provokes; none of it is ours to show
        raise LogError(f"{path}: not a readable ULog ({type(exc).__name__}: {exc})") from None


def read_ulog_log(path: Path) -> FlightLog:
    """The vehicle of the ULog ``path`` and the log's summary; LogError if it cannot be read."""
    ulog = _load(path)
    try:
        s = VehicleSeries(1)
        position_source = s.position_source = _positions(ulog, s)
        _attitudes_and_commands(ulog, s)
        system_id = _status(ulog, s)
        if system_id is None:
            system_id = int(ulog.initial_parameters.get("MAV_SYS_ID", 1))
        s.system_id = system_id
    except (KeyError, ValueError, IndexError, TypeError) as exc:  # a topic without the fields of its definition
        raise LogError(f"{path}: ULog topics damaged ({type(exc).__name__}: {exc})") from None
    messages = sum(len(d.data["timestamp"]) for d in ulog.data_list if "timestamp" in d.data)
    if messages == 0:
        raise LogError(f"{path}: no ULog data message in it")
    skipped = []
    if ulog.dropouts:
        skipped.append(f"{len(ulog.dropouts)} dropouts ({sum(d.duration for d in ulog.dropouts)} ms lost by the logger)")
    if ulog.file_corruption:
        skipped.append("corrupt data (pyulog resynchronised)")
    release = str(ulog.msg_info_dict.get("ver_sw", ""))[:8] or "unknown version"
    detail = (f"PX4 {release} on {ulog.msg_info_dict.get('ver_hw', 'unknown hardware')}, {s.kind_detail or 'no vehicle_status'}"
              f", timestamps {ulog.start_timestamp / 1e6:.1f}-{ulog.last_timestamp / 1e6:.1f} s, positions from "
              f"{position_source}")
    summary = LogSummary(str(path), "ULog", messages=messages, kinds=len({d.name for d in ulog.data_list}), detail=detail,
                         skipped=skipped, systems=f"{system_id}", counts={"dropouts": len(ulog.dropouts)})
    s.sort()
    return FlightLog({system_id: s} if s.position or s.attitude else {}, summary)
