"""Telemetry in wire units: one function from an aircraft snapshot to each streamed MAVLink message.

Positions go out in the formation's frame about the scenario's origin (``mission.geodetic``),
times as simulated ``time_boot_ms``, speeds in cm/s where MAVLink wants integers, yaw in
[-pi, pi) in ATTITUDE as ArduPilot sends it.
"""

from __future__ import annotations

import math

from mavlink.dialect import mavlink
from mavlink.shared_message import SharedMessage
from mission.geodetic import GeodeticOrigin, geodetic_from_ned
from mission.physics import wrap_pi
from sim.sensors import GpsFix, fix_of
from sim.snapshot import AircraftSnapshot

__all__ = ["SIM_EPOCH_UNIX_S", "sim_unix_us", "encode_telemetry", "encode_traffic"]

SIM_EPOCH_UNIX_S = 1767225600  # simulated t = 0 is 2026-01-01T00:00:00Z (SYSTEM_TIME, tlog stamps)


def sim_unix_us(now_s: float) -> int:
    """Simulated time ``now_s`` as microseconds since the Unix epoch (SYSTEM_TIME's time_unix_usec, tlog stamps)."""
    return int(SIM_EPOCH_UNIX_S * 1_000_000 + round(now_s * 1e6))


def encode_telemetry(codec: "mavlink.MAVLink", msg_id: int, snapshot: AircraftSnapshot, origin: GeodeticOrigin,
                     now_s: float, system_id: int, fix: GpsFix | None = None):
    """The message ``msg_id`` describing ``snapshot`` at simulated ``now_s`` (None if not a telemetry message).

    GPS_RAW_INT shows ``fix`` (the newest raw GPS fix, stamped with its own time) when given, else the snapshot.
    """
    ms = int(round(now_s * 1000.0))
    s = snapshot
    if msg_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        lat, lon, _ = geodetic_from_ned(origin, s.north_m, s.east_m)
        return codec.global_position_int_encode(
            ms, int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7)), int(round(s.altitude_m * 1000)),
            int(round((s.altitude_m - origin.altitude_m) * 1000)), _cm_s(s.velocity_north_m_s),
            _cm_s(s.velocity_east_m_s), _cm_s(s.velocity_down_m_s), int(round(math.degrees(s.yaw_rad) * 100)) % 36000)
    if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        return codec.local_position_ned_encode(
            ms, s.north_m, s.east_m, origin.altitude_m - s.altitude_m,
            s.velocity_north_m_s, s.velocity_east_m_s, s.velocity_down_m_s)
    if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
        yaw = wrap_pi(s.yaw_rad)  # ArduPilot reports yaw in [-pi, pi)
        return codec.attitude_encode(ms, s.roll_rad, s.pitch_rad, yaw, s.roll_rate_rad_s,
                                     s.pitch_rate_rad_s, s.yaw_rate_rad_s)
    if msg_id == mavlink.MAVLINK_MSG_ID_VFR_HUD:
        return codec.vfr_hud_encode(
            s.airspeed_m_s, math.hypot(s.velocity_north_m_s, s.velocity_east_m_s),
            int(round(math.degrees(s.yaw_rad))) % 360, int(round(100 * min(max(s.throttle, 0.0), 1.0))),
            s.altitude_m, -s.velocity_down_m_s)
    if msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
        sensors = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | mavlink.MAV_SYS_STATUS_SENSOR_GPS
                   | mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE)
        healthy = sensors | mavlink.MAV_SYS_STATUS_GEOFENCE  # ArduPilot: fence bit healthy = no breach
        return codec.sys_status_encode(sensors, sensors, healthy, 0, 12600, -1, -1, 0, 0, 0, 0, 0, 0)
    if msg_id == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
        return codec.system_time_encode(sim_unix_us(now_s), ms)
    if msg_id == mavlink.MAVLINK_MSG_ID_GPS_RAW_INT:  # a healthy 3D fix, as the receiver delivered it
        f = fix if fix is not None else fix_of(now_s, s)
        lat, lon, _ = geodetic_from_ned(origin, f.north_m, f.east_m)
        ground_speed = math.hypot(f.velocity_north_m_s, f.velocity_east_m_s)
        course_cdeg = int(round(math.degrees(math.atan2(f.velocity_east_m_s, f.velocity_north_m_s)) * 100)) % 36000
        return codec.gps_raw_int_encode(
            int(round(f.time_s * 1e6)), mavlink.GPS_FIX_TYPE_3D_FIX, int(round(float(lat) * 1e7)),
            int(round(float(lon) * 1e7)), int(round(f.altitude_m * 1000)), 80, 120,
            min(int(round(ground_speed * 100)), 65534), course_cdeg, 12)
    if msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:  # a fixed-wing in flight (the bench starts airborne)
        return codec.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_FW, mavlink.MAV_LANDED_STATE_IN_AIR)
    if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
        o = origin
        return codec.home_position_encode(int(round(o.latitude_deg * 1e7)), int(round(o.longitude_deg * 1e7)),
                                          int(round(o.altitude_m * 1000)), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
                                          0.0, 0.0, 0.0)
    if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
        version = (0 << 24) | (1 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_DEV  # formation 0.1.0
        return codec.autopilot_version_encode(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, system_id)
    return None


def encode_traffic(traffic: list[tuple[int, AircraftSnapshot]], origin: GeodeticOrigin) -> list[SharedMessage]:
    """ADSB_VEHICLE for each (system id, snapshot) of ``traffic`` (ICAO address = the system id), as an ADS-B In
    receiver reports it: geometric altitude, heading = course over ground, horizontal and vertical speed. Every
    vehicle's receiver hears the same report of an aircraft: each is made once, for any vehicle to send
    (``SharedMessage``)."""
    flags = (mavlink.ADSB_FLAGS_VALID_COORDS | mavlink.ADSB_FLAGS_VALID_ALTITUDE | mavlink.ADSB_FLAGS_VALID_HEADING
             | mavlink.ADSB_FLAGS_VALID_VELOCITY | mavlink.ADSB_FLAGS_VALID_CALLSIGN)
    out = []
    for system_id, snap in traffic:
        lat, lon, _ = geodetic_from_ned(origin, snap.north_m, snap.east_m)
        course = math.degrees(math.atan2(snap.velocity_east_m_s, snap.velocity_north_m_s)) % 360.0
        speed = math.hypot(snap.velocity_north_m_s, snap.velocity_east_m_s)
        out.append(SharedMessage(mavlink.MAVLink_adsb_vehicle_message(
            system_id, int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7)),
            mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC, int(round(snap.altitude_m * 1000)), int(round(course * 100)) % 36000,
            min(int(round(speed * 100)), 65535), max(-32768, min(32767, int(round(-snap.velocity_down_m_s * 100)))),
            f"UAV{system_id}".encode("ascii"), mavlink.ADSB_EMITTER_TYPE_UAV, 0, flags, 0)))
    return out


def _cm_s(v_m_s: float) -> int:
    return max(-32768, min(32767, int(round(v_m_s * 100))))

