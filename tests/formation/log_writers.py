"""Test writers: a project tlog converted into an ArduPilot DataFlash log and into a PX4 ULog.

Both are written byte by byte from the formats' definitions, independently of the project's
readers (DataFlash: FMT messages then records, each ``A3 95 <type> <payload>``; ULog: the
16-byte header, flag bits, info, parameter, format and add-logged messages, then data
messages). The conversion reads the tlog's raw MAVLink messages, not the project's
``VehicleSeries``, so a round trip tests the readers against the tlog reader.

What goes where (the vehicle's time_boot_ms becomes TimeUS / timestamp in microseconds):
- GLOBAL_POSITION_INT: DataFlash POS (Lat/Lng degE7 as ``L``, Alt) and GPS (Status 3, Spd,
  GCrs); ULog vehicle_global_position (lat, lon as double degrees, alt) and
  vehicle_local_position (vx, vy);
- ATTITUDE: ATT (DesRoll = the roll command in force, Roll, Pitch, Yaw, float degrees);
  vehicle_attitude (q);
- VFR_HUD: ARSP.Airspeed; airspeed_validated.true_airspeed_m_s;
- SET_ATTITUDE_TARGET sent to the vehicle: ATT.DesRoll from its time on;
  vehicle_attitude_setpoint.roll_body at its time;
- MAV_CMD_GUIDED_CHANGE_SPEED: TECS.spdem; tecs_status.airspeed_sp, at the vehicle's time;
- HEARTBEAT: MODE (on a change) and STAT (Armed, and isFlying from the last EXTENDED_SYS_STATE);
  vehicle_status (GUIDED as OFFBOARD, arming state, fixed wing);
- EXTENDED_SYS_STATE: vehicle_land_detected.landed;
- HOME_POSITION: ORGN (Type 1, home); home_position.
"""

from __future__ import annotations

import bisect
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

from mavlink.attitude import euler_to_quaternion, quaternion_to_euler
from mavlink.dialect import AUTOPILOT_COMPONENT, mavlink
from mavlink.modes import GUIDED
from mavlink.tlog import read_tlog


@dataclass
class Flight:
    """The events of one vehicle's tlog in file order, in the vehicle's time (us): what the writers write."""

    system_id: int
    events: list = field(default_factory=list)
    """(kind, time_us, values dict) in file order."""


def flight_of_tlog(path: Path) -> Flight:
    """The events of the autopilot of the first system in the tlog ``path`` and the commands sent to it."""
    records, _ = read_tlog(path, {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SET_ATTITUDE_TARGET",
                                  "COMMAND_INT", "EXTENDED_SYS_STATE", "HOME_POSITION"})
    system = next(r.message.get_srcSystem() for r in records if r.message.get_type() == "ATTITUDE")
    flight = Flight(system)
    clock_us = None
    flying = False
    for r in records:
        m = r.message
        kind, own = m.get_type(), m.get_srcSystem() == system and m.get_srcComponent() == AUTOPILOT_COMPONENT
        if own and kind in ("GLOBAL_POSITION_INT", "ATTITUDE"):
            clock_us = m.time_boot_ms * 1000
        if clock_us is None:
            continue
        if own and kind == "GLOBAL_POSITION_INT":
            flight.events.append(("position", clock_us, {"lat_e7": m.lat, "lon_e7": m.lon, "alt_m": m.alt / 1000.0,
                                                         "vn": m.vx / 100.0, "ve": m.vy / 100.0}))
        elif own and kind == "ATTITUDE":
            flight.events.append(("attitude", clock_us, {"roll": m.roll, "pitch": m.pitch, "yaw": m.yaw}))
        elif own and kind == "EXTENDED_SYS_STATE":
            flying = m.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
            flight.events.append(("landed", clock_us, {"landed": not flying}))
        elif own and kind == "HOME_POSITION":
            flight.events.append(("home", clock_us, {"lat_e7": m.latitude, "lon_e7": m.longitude,
                                                     "alt_m": m.altitude / 1000.0}))
        elif own and kind == "VFR_HUD":
            flight.events.append(("airspeed", clock_us, {"airspeed": m.airspeed}))
        elif own and kind == "HEARTBEAT":
            armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            flight.events.append(("status", clock_us, {"mode": m.custom_mode, "armed": armed, "flying": flying}))
        elif not own and kind == "SET_ATTITUDE_TARGET" and m.target_system == system:
            flight.events.append(("roll_command", m.time_boot_ms * 1000, {"roll": quaternion_to_euler(m.q)[0]}))
        elif (not own and kind == "COMMAND_INT" and m.target_system == system
              and m.command == mavlink.MAV_CMD_GUIDED_CHANGE_SPEED):
            flight.events.append(("airspeed_command", clock_us, {"airspeed": float(m.param2)}))
    return flight


# --- DataFlash -------------------------------------------------------------------------------------------

_DF_HEAD = b"\xa3\x95"
_GPS_WEEK, _GPS_START_MS, _WEEK_MS = 2400, 200_000_000, 7 * 86_400_000
_DF_STRUCT = {"Q": "Q", "B": "B", "M": "B", "L": "i", "f": "f", "i": "i", "I": "I", "H": "H", "N": "16s", "Z": "64s", "n": "4s"}
_DF_FORMATS = {  # name: (type id, format, columns)
    "PARM": (64, "QNf", "TimeUS,Name,Value"),
    "MSG": (65, "QZ", "TimeUS,Message"),
    "POS": (66, "QLLff", "TimeUS,Lat,Lng,Alt,RelHomeAlt"),
    "GPS": (67, "QBBIHLLfff", "TimeUS,I,Status,GMS,GWk,Lat,Lng,Alt,Spd,GCrs"),
    "ATT": (68, "Qffffff", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw"),
    "ARSP": (69, "QBf", "TimeUS,I,Airspeed"),
    "TECS": (70, "Qf", "TimeUS,spdem"),
    "MODE": (71, "QMBB", "TimeUS,Mode,ModeNum,Rsn"),
    "STAT": (72, "QBB", "TimeUS,isFlying,Armed"),
    "IMU": (73, "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"),
    "ORGN": (74, "QBLLf", "TimeUS,Type,Lat,Lng,Alt"),
    "AHR2": (75, "QfffLLf", "TimeUS,Roll,Pitch,Yaw,Lat,Lng,Alt"),
    "CTUN": (76, "Qf", "TimeUS,NavRoll"),
}


def _df_struct(fmt: str) -> struct.Struct:
    return struct.Struct("<" + "".join(_DF_STRUCT[c] for c in fmt))


class DataFlashWriter:
    """Writes FMT messages for ``_DF_FORMATS`` then records, as ArduPilot's logger does."""

    def __init__(self, fh) -> None:
        self.fh = fh
        fmt_struct = struct.Struct("<BB4s16s64s")
        self.fh.write(_DF_HEAD + bytes([128]) + fmt_struct.pack(128, 3 + fmt_struct.size, b"FMT", b"BBnNZ",
                                                                 b"Type,Length,Name,Format,Columns"))
        self.structs = {}
        for name, (type_id, fmt, columns) in _DF_FORMATS.items():
            s = _df_struct(fmt)
            self.structs[name] = (type_id, s)
            self.fh.write(_DF_HEAD + bytes([128]) + fmt_struct.pack(type_id, 3 + s.size, name.encode(), fmt.encode(),
                                                                     columns.encode()))

    def write(self, name: str, *values) -> None:
        """One record of message ``name`` (values in the FMT's order; strings as bytes)."""
        type_id, s = self.structs[name]
        self.fh.write(_DF_HEAD + bytes([type_id]) + s.pack(*values))


def write_dataflash(flight: Flight, path: Path, *, time_offset_us: int = 0, writer: DataFlashWriter | None = None,
                    imu_per_attitude: int = 0, ahrs_only: bool = False,
                    firmware: bytes = b"ArduPlane V4.5.0 (formation round trip)") -> None:
    """The DataFlash log of ``flight`` (appended to ``writer`` if given, its times shifted by ``time_offset_us``).

    ``imu_per_attitude`` IMU records (which the readers step over) follow each attitude, as the
    high-rate sensor messages of a real log do. ``ahrs_only``: a reduced log without POS and
    ATT, the states in AHR2 (at the attitudes' times) and the roll command in CTUN.NavRoll.
    ``firmware`` is the MSG banner (which tells the vehicle's kind).
    """
    fh = None
    if writer is None:
        fh = open(path, "wb")
        writer = DataFlashWriter(fh)
        writer.write("MSG", 0, firmware)
        writer.write("PARM", 0, b"SYSID_THISMAV", float(flight.system_id))
    roll_commands = sorted((t + time_offset_us, e["roll"]) for kind, t, e in flight.events if kind == "roll_command")
    command_times = [t for t, _ in roll_commands]
    mode = last_position = None
    for kind, t, e in flight.events:
        t += time_offset_us
        if kind == "position" and ahrs_only:
            last_position = e
        elif kind == "attitude" and ahrs_only and last_position is not None:
            writer.write("AHR2", t, math.degrees(e["roll"]), math.degrees(e["pitch"]), math.degrees(e["yaw"]) % 360.0,
                         last_position["lat_e7"], last_position["lon_e7"], last_position["alt_m"])
        elif kind == "roll_command" and ahrs_only:
            writer.write("CTUN", t, math.degrees(e["roll"]))
        elif kind == "position":
            writer.write("POS", t, e["lat_e7"], e["lon_e7"], e["alt_m"], 0.0)
            speed, course = math.hypot(e["vn"], e["ve"]), math.degrees(math.atan2(e["ve"], e["vn"]))
            gps_ms = (_GPS_START_MS + t // 1000) % _WEEK_MS  # GPS time of week, as a receiver reports it
            writer.write("GPS", t, 0, 3, gps_ms, _GPS_WEEK, e["lat_e7"], e["lon_e7"], e["alt_m"], speed, course)
        elif kind == "attitude" and not ahrs_only:
            i = bisect.bisect_right(command_times, t)
            des_roll = math.degrees(roll_commands[i - 1][1] if i else e["roll"])
            writer.write("ATT", t, des_roll, math.degrees(e["roll"]), 0.0, math.degrees(e["pitch"]), 0.0,
                         math.degrees(e["yaw"]) % 360.0)
            for i in range(imu_per_attitude):
                writer.write("IMU", t, i % 3, 0.01, 0.02, 0.03, 0.0, 0.0, -9.81)
        elif kind == "airspeed":
            writer.write("ARSP", t, 0, e["airspeed"])
        elif kind == "home":
            writer.write("ORGN", t, 1, e["lat_e7"], e["lon_e7"], e["alt_m"])
        elif kind == "airspeed_command":
            writer.write("TECS", t, e["airspeed"])
        elif kind == "status":
            if e["mode"] != mode:
                writer.write("MODE", t, e["mode"], e["mode"], 0)
                mode = e["mode"]
            writer.write("STAT", t, int(e["flying"]), int(e["armed"]))
    if fh is not None:
        fh.close()


# --- ULog ------------------------------------------------------------------------------------------------

_ULOG_TYPES = {"uint64_t": "Q", "int32_t": "i", "uint8_t": "B", "bool": "?", "float": "f", "double": "d"}
_ULOG_TOPICS = {  # name: fields (type, name), timestamp first
    "vehicle_global_position": [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")],
    "vehicle_local_position": [("uint64_t", "timestamp"), ("float", "vx"), ("float", "vy"), ("bool", "v_xy_valid")],
    "vehicle_attitude": [("uint64_t", "timestamp"), ("float[4]", "q")],
    "vehicle_attitude_setpoint": [("uint64_t", "timestamp"), ("float", "roll_body")],
    "airspeed_validated": [("uint64_t", "timestamp"), ("float", "true_airspeed_m_s")],
    "tecs_status": [("uint64_t", "timestamp"), ("float", "airspeed_sp")],
    "vehicle_status": [("uint64_t", "timestamp"), ("uint8_t", "nav_state"), ("uint8_t", "arming_state"),
                       ("uint8_t", "vehicle_type"), ("bool", "is_vtol"), ("uint8_t", "system_id")],
    "vehicle_land_detected": [("uint64_t", "timestamp"), ("bool", "landed")],
    "home_position": [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")],
}
_PX4_OFFBOARD, _PX4_MANUAL, _PX4_ARMED, _PX4_STANDBY, _PX4_FIXED_WING = 14, 0, 2, 1, 2


def _ulog_message(kind: bytes, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), kind[0]) + body


def _ulog_struct(fields) -> struct.Struct:
    codes = ""
    for type_name, _ in fields:
        base, _, count = type_name.partition("[")
        codes += _ULOG_TYPES[base] * (int(count[:-1]) if count else 1)
    return struct.Struct("<" + codes)


_LOCAL_POSITION = [("uint64_t", "timestamp"), ("float", "x"), ("float", "y"), ("float", "z"), ("float", "vx"),
                   ("float", "vy"), ("bool", "v_xy_valid"), ("uint64_t", "ref_timestamp"), ("double", "ref_lat"),
                   ("double", "ref_lon"), ("float", "ref_alt")]


def write_ulog(flight: Flight, path: Path, *, local_only: bool = False, vehicle_type: int = _PX4_FIXED_WING) -> None:
    """The ULog of ``flight``: header, definitions (info, MAV_SYS_ID, formats, subscriptions), then data.

    ``local_only``: no vehicle_global_position; the positions as vehicle_local_position x, y, z
    (m, NED) about a reference at the first position, as PX4 logs them before its global one.
    ``vehicle_type``: vehicle_status.vehicle_type (1 rotary wing, 2 fixed wing).
    """
    from mission.geodetic import GeodeticOrigin, ned_from_geodetic

    topics = dict(_ULOG_TOPICS)
    reference = None
    if local_only:
        del topics["vehicle_global_position"]
        topics["vehicle_local_position"] = _LOCAL_POSITION
        first = next(e for kind, _, e in flight.events if kind == "position")
        reference = GeodeticOrigin(first["lat_e7"] * 1e-7, first["lon_e7"] * 1e-7, first["alt_m"])
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
    out += _ulog_message(b"B", bytes(16) + bytes(24))  # flag bits: no compat/incompat flags, no appended data
    key = b"char[3] sys_name"
    out += _ulog_message(b"I", bytes([len(key)]) + key + b"PX4")
    key = b"int32_t MAV_SYS_ID"
    out += _ulog_message(b"P", bytes([len(key)]) + key + struct.pack("<i", flight.system_id))
    structs = {}
    for msg_id, (name, fields) in enumerate(topics.items()):
        out += _ulog_message(b"F", f"{name}:{''.join(f'{t} {n};' for t, n in fields)}".encode())
        structs[name] = (msg_id, _ulog_struct(fields))
    for name, (msg_id, _) in structs.items():
        out += _ulog_message(b"A", struct.pack("<BH", 0, msg_id) + name.encode())

    def data(name: str, *values) -> None:
        msg_id, s = structs[name]
        out.extend(_ulog_message(b"D", struct.pack("<H", msg_id) + s.pack(*values)))

    for kind, t, e in flight.events:
        if kind == "position" and reference is not None:
            north, east, down = ned_from_geodetic(reference, e["lat_e7"] * 1e-7, e["lon_e7"] * 1e-7, e["alt_m"])
            data("vehicle_local_position", t, north, east, down, e["vn"], e["ve"], True, 1, reference.latitude_deg,
                 reference.longitude_deg, reference.altitude_m)
        elif kind == "position":
            data("vehicle_global_position", t, e["lat_e7"] * 1e-7, e["lon_e7"] * 1e-7, e["alt_m"])
            data("vehicle_local_position", t, e["vn"], e["ve"], True)
        elif kind == "attitude":
            data("vehicle_attitude", t, *euler_to_quaternion(e["roll"], e["pitch"], e["yaw"]))
        elif kind == "roll_command":
            data("vehicle_attitude_setpoint", t, e["roll"])
        elif kind == "airspeed":
            data("airspeed_validated", t, e["airspeed"])
        elif kind == "airspeed_command":
            data("tecs_status", t, e["airspeed"])
        elif kind == "status":
            data("vehicle_status", t, _PX4_OFFBOARD if e["mode"] == GUIDED else _PX4_MANUAL,
                 _PX4_ARMED if e["armed"] else _PX4_STANDBY, vehicle_type, False, flight.system_id)
        elif kind == "landed":
            data("vehicle_land_detected", t, e["landed"])
        elif kind == "home":
            data("home_position", t, e["lat_e7"] * 1e-7, e["lon_e7"] * 1e-7, e["alt_m"])
    Path(path).write_bytes(bytes(out))


# --- generated flights and long logs ----------------------------------------------------------------------

def circling_flight(seconds: float, system_id: int = 1, rate_hz: float = 10.0) -> Flight:
    """A plane at 22 m/s in GUIDED, armed and in the air, banking 20 deg left and right every 10 s (from 0 s on).

    The roll follows its command with a 0.5 s time constant; the airspeed command is 22 m/s throughout.
    """
    flight = Flight(system_id)
    lat0, lon0, speed, roll, heading, north, east = -35.36, 149.16, 22.0, 0.0, 0.0, 0.0, 0.0
    dt = 1.0 / rate_hz
    for k in range(int(seconds * rate_hz)):
        t_us = int(round(k * dt * 1e6))
        command = math.radians(20.0) * (1 if (k * dt // 10) % 2 == 0 else -1)
        if k % int(rate_hz) == 0:
            flight.events.append(("status", t_us, {"mode": GUIDED, "armed": True, "flying": True}))
            flight.events.append(("landed", t_us, {"landed": False}))
        if k % int(rate_hz / 2) == 0:
            flight.events.append(("roll_command", t_us, {"roll": command}))
            flight.events.append(("airspeed_command", t_us, {"airspeed": speed}))
        vn, ve = speed * math.cos(heading), speed * math.sin(heading)
        flight.events.append(("position", t_us, {"lat_e7": int(round((lat0 + north / 111_000.0) * 1e7)),
                                                 "lon_e7": int(round((lon0 + east / 91_000.0) * 1e7)),
                                                 "alt_m": 600.0, "vn": vn, "ve": ve}))
        flight.events.append(("attitude", t_us, {"roll": roll, "pitch": 0.02, "yaw": heading}))
        flight.events.append(("airspeed", t_us, {"airspeed": speed}))
        roll += (command - roll) * (1 - math.exp(-dt / 0.5))
        heading = (heading + 9.81 * math.tan(roll) / speed * dt + math.pi) % (2 * math.pi) - math.pi
        north, east = north + vn * dt, east + ve * dt
    return flight


def write_long_dataflash(flight: Flight, path: Path, target_mb: float, imu_per_attitude: int = 8) -> int:
    """A DataFlash log of about ``target_mb`` MB: ``flight`` flown again and again, its clock running on.

    Each attitude is followed by ``imu_per_attitude`` IMU records, as a real log is mostly sensor
    messages. Returns the number of repetitions.
    """
    duration_us = max(t for _, t, _ in flight.events) + 100_000
    repeats = 0
    with open(path, "wb") as fh:
        writer = DataFlashWriter(fh)
        writer.write("MSG", 0, b"ArduPlane V4.5.0 (formation long log)")
        writer.write("PARM", 0, b"SYSID_THISMAV", float(flight.system_id))
        while fh.tell() < target_mb * 1e6:
            write_dataflash(flight, path, time_offset_us=repeats * duration_us, writer=writer,
                            imu_per_attitude=imu_per_attitude)
            repeats += 1
    return repeats


if __name__ == "__main__":  # python -m tests.formation.log_writers OUT.bin [MEGABYTES [TLOG]]
    import sys

    out, megabytes = Path(sys.argv[1]), float(sys.argv[2]) if len(sys.argv) > 2 else 100.0
    source = flight_of_tlog(Path(sys.argv[3])) if len(sys.argv) > 3 else circling_flight(200.0)
    n = write_long_dataflash(source, out, megabytes)
    print(f"wrote {out}: {out.stat().st_size / 1e6:.1f} MB, {n} repetitions of the flight")
