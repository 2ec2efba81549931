"""One simulated aircraft as an ArduPlane-like MAVLink vehicle: modes, arming, GUIDED, telemetry.

``SimulatedPlane`` holds no socket and no clock. The endpoint feeds it decoded messages with
the simulated time (``handle``), asks it what to fly (``flight_command``) and which telemetry
is due (``telemetry``). Everything it does follows ArduPlane where the controller needs it
(../shared/MAVLINK.md):

- HEARTBEAT as a fixed-wing ArduPilot vehicle (type 1, autopilot 3) with its mode and armed
  state. Modes MANUAL 0, FBWA 5 and GUIDED 15 are simulated; the others get UNSUPPORTED.
- In GUIDED: SET_ATTITUDE_TARGET sets the roll (from the quaternion, clamped to ROLL_LIMIT_DEG);
  MAV_CMD_GUIDED_CHANGE_SPEED and MAV_CMD_DO_CHANGE_SPEED the airspeed (inside AIRSPEED_MIN/MAX,
  else FAILED); MAV_CMD_GUIDED_CHANGE_ALTITUDE the altitude. The attitude override lapses
  GUID_TIMEOUT seconds (simulated) after the last SET_ATTITUDE_TARGET: the aircraft then holds
  its heading, airspeed and altitude, and says so by STATUSTEXT. Outside GUIDED it does the same.
- Every COMMAND_LONG / COMMAND_INT gets a COMMAND_ACK (UNSUPPORTED for unknown commands,
  DENIED for NaN, infinite or impossible parameters). SET_MODE is acknowledged as ArduPilot does.
- Parameters are a real set: changing one changes the flight.

The aircraft is airborne from the start (a simulator of formation flight, not of take-off);
it starts in MANUAL, disarmed, and arming is a state the vehicle reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable

from bridge.telemetry import encode_telemetry
from mavlink.attitude import quaternion_to_euler
from mavlink.dialect import mavlink
from mavlink.modes import FBWA, GUIDED, MANUAL, mode_name
from mission.geodetic import GeodeticOrigin
from mission.physics import GRAVITY_M_S2, wrap_pi
from sim.snapshot import AircraftSnapshot

__all__ = ["MODES", "VehicleLimits", "Tunable", "Counters", "SimulatedPlane", "DEFAULT_RATES_HZ"]

MODES = MappingProxyType({"MANUAL": MANUAL, "FBWA": FBWA, "GUIDED": GUIDED})
"""The ArduPlane modes this endpoint simulates."""
_HEADING_HOLD_GAIN_1_S = 0.25  # commanded turn rate per radian of heading error, while holding

DEFAULT_RATES_HZ = MappingProxyType({
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 4.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 4.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 4.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 4.0,
})
_STREAMABLE = set(DEFAULT_RATES_HZ) | {mavlink.MAVLINK_MSG_ID_HOME_POSITION}
# REQUEST_DATA_STREAM groups, as ArduPilot maps them
_DATA_STREAMS = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME),
    mavlink.MAV_DATA_STREAM_POSITION: (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    mavlink.MAV_DATA_STREAM_EXTRA1: (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink.MAV_DATA_STREAM_EXTRA2: (mavlink.MAVLINK_MSG_ID_VFR_HUD,),
}
_ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
_MAX_PARAM_INDEX = 65535


@dataclass(frozen=True)
class VehicleLimits:
    """What the aircraft accepts; the parameters start from these and are clamped to them."""

    airspeed_min_m_s: float
    airspeed_max_m_s: float
    roll_max_deg: float
    altitude_min_m: float
    altitude_max_m: float

    def __post_init__(self) -> None:
        if not 0 < self.airspeed_min_m_s < self.airspeed_max_m_s:
            raise ValueError(f"VehicleLimits: need 0 < airspeed_min_m_s < airspeed_max_m_s, got {self}")
        if not 0 < self.roll_max_deg < 90:
            raise ValueError(f"VehicleLimits.roll_max_deg must be in (0, 90), got {self.roll_max_deg}")
        if not self.altitude_min_m < self.altitude_max_m:
            raise ValueError(f"VehicleLimits: altitude_min_m must be below altitude_max_m, got {self}")


@dataclass(frozen=True)
class Tunable:
    """A plant parameter exposed as a MAVLink parameter."""

    name: str
    read: Callable[[], float]
    write: Callable[[float], None]
    minimum: float
    maximum: float


@dataclass
class _Param:
    name: str
    value: float
    minimum: float
    maximum: float
    apply: Callable[[float], None] | None = None


@dataclass
class Counters:
    """What the vehicle refused or noticed; all zero in a clean session."""

    messages: int = 0
    commands: int = 0
    nacked_commands: int = 0
    ignored_not_guided: int = 0
    invalid_fields: int = 0
    other_system: int = 0
    bad_param_sets: int = 0
    guided_timeouts: int = 0
    by_kind: dict = field(default_factory=dict)


class SimulatedPlane:
    """The ArduPlane-like behaviour of one aircraft. Times are simulated seconds."""

    def __init__(self, system_id: int, codec: "mavlink.MAVLink", origin: GeodeticOrigin, limits: VehicleLimits,
                 initial: AircraftSnapshot, *, guided_timeout_s: float = 3.0, tunables: tuple[Tunable, ...] = (),
                 airspeed_range_m_s: tuple[float, float] | None = None) -> None:
        if not (math.isfinite(guided_timeout_s) and guided_timeout_s > 0):
            raise ValueError(f"guided_timeout_s must be > 0, got {guided_timeout_s!r}")
        self.system_id = system_id
        self.codec = codec
        self.origin = origin
        self.limits = limits
        self.mode = MODES["MANUAL"]
        self.armed = False
        self.counters = Counters()
        self._params: dict[str, _Param] = {}
        self._add_param("GUID_TIMEOUT", guided_timeout_s, 0.1, 60.0)
        v_min, v_max = airspeed_range_m_s or (limits.airspeed_min_m_s, limits.airspeed_max_m_s)
        if not limits.airspeed_min_m_s <= v_min < v_max <= limits.airspeed_max_m_s:
            raise ValueError(f"airspeed range {v_min}..{v_max} m/s is outside the limits {limits}")
        self._add_param("AIRSPEED_MIN", v_min, limits.airspeed_min_m_s, limits.airspeed_max_m_s)
        self._add_param("AIRSPEED_MAX", v_max, limits.airspeed_min_m_s, limits.airspeed_max_m_s)
        self._add_param("ROLL_LIMIT_DEG", limits.roll_max_deg, 1.0, limits.roll_max_deg)
        for t in tunables:
            self._add_param(t.name, t.read(), t.minimum, t.maximum, t.write)
        self.target_airspeed_m_s = self._clamp_airspeed(initial.airspeed_m_s)
        self.target_altitude_m = initial.altitude_m
        self.target_roll_rad = 0.0
        self.hold_heading_rad = initial.yaw_rad
        self.override_until_s = -math.inf  # GUIDED roll override valid until this simulated time
        self.holding = True
        self.answered_ms: int | None = None  # time_boot_ms of the last SET_ATTITUDE_TARGET
        self.last_snapshot = initial
        self._intervals_s = {mid: 1.0 / hz for mid, hz in DEFAULT_RATES_HZ.items()}
        self._next_due_s = {mid: 0.0 for mid in self._intervals_s}
        self._outbox: list = []

    # ---------------------------------------------------------------- parameters
    def _add_param(self, name: str, value: float, minimum: float, maximum: float,
                   apply: Callable[[float], None] | None = None) -> None:
        if len(name) > 16:
            raise ValueError(f"parameter name {name!r} is longer than MAVLink's 16 characters")
        self._params[name] = _Param(name, float(value), float(minimum), float(maximum), apply)

    def param(self, name: str) -> float:
        return self._params[name].value

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter for real; False (and nothing changed) when the value is not allowed."""
        p = self._params.get(name)
        if p is None or not math.isfinite(value) or not p.minimum <= value <= p.maximum:
            self.counters.bad_param_sets += 1
            return False
        if name == "AIRSPEED_MIN" and value >= self.param("AIRSPEED_MAX"):
            self.counters.bad_param_sets += 1
            return False
        if name == "AIRSPEED_MAX" and value <= self.param("AIRSPEED_MIN"):
            self.counters.bad_param_sets += 1
            return False
        if p.apply is not None:
            p.apply(value)
        p.value = float(value)
        self.target_airspeed_m_s = self._clamp_airspeed(self.target_airspeed_m_s)
        return True

    def _param_value(self, name: str):
        names = list(self._params)
        return self.codec.param_value_encode(name.encode("ascii"), self._params[name].value,
                                             mavlink.MAV_PARAM_TYPE_REAL32, len(names), names.index(name))

    # ---------------------------------------------------------------- helpers
    def _count(self, kind: str) -> None:
        self.counters.by_kind[kind] = self.counters.by_kind.get(kind, 0) + 1

    def _clamp_airspeed(self, v: float) -> float:
        return min(max(v, self.param("AIRSPEED_MIN")), self.param("AIRSPEED_MAX"))

    @property
    def roll_limit_rad(self) -> float:
        return math.radians(self.param("ROLL_LIMIT_DEG"))

    @property
    def guided(self) -> bool:
        return self.mode == MODES["GUIDED"]

    def statustext(self, severity: int, text: str) -> None:
        self._outbox.append(self.codec.statustext_encode(severity, text[:50].encode("ascii", "replace")))

    def take_outbox(self) -> list:
        out, self._outbox = self._outbox, []
        return out

    def _ack(self, command: int, result: int, msg) -> object:
        if result != mavlink.MAV_RESULT_ACCEPTED:
            self.counters.nacked_commands += 1
        return self.codec.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _for_me(self, msg) -> bool:
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.system_id):
            self.counters.other_system += 1
            return False
        return True

    def _set_mode(self, custom_mode: float, now_s: float) -> int:
        if not math.isfinite(custom_mode) or custom_mode != int(custom_mode):
            return mavlink.MAV_RESULT_DENIED
        mode = int(custom_mode)
        if mode not in MODES.values():
            return mavlink.MAV_RESULT_UNSUPPORTED
        if mode != self.mode:
            self.mode = mode
            self._start_hold(announce=False)
            self.statustext(mavlink.MAV_SEVERITY_INFO, f"Mode {mode_name(mode)}")
        return mavlink.MAV_RESULT_ACCEPTED

    def _start_hold(self, announce: bool) -> None:
        self.holding = True
        self.override_until_s = -math.inf
        snap = self.last_snapshot
        self.hold_heading_rad = snap.yaw_rad
        if announce:
            self.counters.guided_timeouts += 1
            self.statustext(mavlink.MAV_SEVERITY_WARNING,
                            f"Guided timeout: hold hdg {math.degrees(snap.yaw_rad):.0f} "
                            f"{self.target_airspeed_m_s:.0f}m/s {self.target_altitude_m:.0f}m")

    # ---------------------------------------------------------------- what to fly
    def flight_command(self, now_s: float, snapshot: AircraftSnapshot) -> tuple[float, float, float]:
        """(airspeed_m_s, roll_rad, altitude_m) for the inner loop at ``now_s``."""
        self.last_snapshot = snapshot
        if self.guided and not self.holding and now_s > self.override_until_s:
            self._start_hold(announce=True)
        if self.guided and not self.holding:
            roll = self.target_roll_rad
        else:  # hold the heading: a coordinated turn at a rate proportional to the heading error
            error = wrap_pi(self.hold_heading_rad - snapshot.yaw_rad)
            rate = _HEADING_HOLD_GAIN_1_S * error
            roll = math.atan(rate * max(snapshot.airspeed_m_s, 1.0) / GRAVITY_M_S2)
        limit = self.roll_limit_rad
        return self._clamp_airspeed(self.target_airspeed_m_s), max(-limit, min(limit, roll)), self.target_altitude_m

    # ---------------------------------------------------------------- incoming
    def handle(self, msg, now_s: float) -> list:
        """React to one decoded message at simulated ``now_s``; returns the replies."""
        self.counters.messages += 1
        kind = msg.get_type()
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is None:
            self._count(kind)
            return []
        if not self._for_me(msg):
            return []
        return handler(msg, now_s) or []

    def _on_heartbeat(self, msg, now_s):
        return []

    def _on_set_attitude_target(self, msg, now_s):
        if not self.guided:
            self.counters.ignored_not_guided += 1
            return []
        if msg.type_mask & _ATTITUDE_IGNORE:
            return []
        q = msg.q
        if not all(math.isfinite(v) for v in q) or abs(math.fsum(v * v for v in q) - 1.0) > 0.1:
            self.counters.invalid_fields += 1
            return []
        roll, _, _ = quaternion_to_euler(q)
        limit = self.roll_limit_rad
        self.target_roll_rad = max(-limit, min(limit, roll))
        self.override_until_s = now_s + self.param("GUID_TIMEOUT")
        self.answered_ms = int(msg.time_boot_ms)
        if self.holding:
            self.holding = False
        return []

    def _on_set_mode(self, msg, now_s):
        result = self._set_mode(float(msg.custom_mode), now_s)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            self.counters.nacked_commands += 1
        return [self.codec.command_ack_encode(mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0,
                                              msg.get_srcSystem(), msg.get_srcComponent())]

    def _on_request_data_stream(self, msg, now_s):
        groups = list(_DATA_STREAMS) if msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL else [msg.req_stream_id]
        for g in groups:
            for mid in _DATA_STREAMS.get(g, ()):
                self._set_interval(mid, 1.0 / msg.req_message_rate if msg.start_stop and msg.req_message_rate > 0 else None,
                                   now_s)
        return []

    def _on_param_request_list(self, msg, now_s):
        return [self._param_value(name) for name in self._params]

    def _on_param_request_read(self, msg, now_s):
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
        name = name.rstrip("\x00")
        names = list(self._params)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                self._count("PARAM_REQUEST_READ bad index")
                return []
            name = names[msg.param_index]
        if name not in self._params:
            self._count("PARAM_REQUEST_READ unknown")
            return []
        return [self._param_value(name)]

    def _on_param_set(self, msg, now_s):
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
        name = name.rstrip("\x00")
        if name not in self._params:
            self.counters.bad_param_sets += 1
            return []
        self.set_param(name, float(msg.param_value))
        return [self._param_value(name)]  # the value in force, changed or not, as ArduPilot answers

    def _on_command_long(self, msg, now_s):
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return [self._ack(msg.command, self._command(msg.command, params, None, now_s), msg)] + self.take_outbox()

    def _on_command_int(self, msg, now_s):
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        return [self._ack(msg.command, self._command(msg.command, params, msg.frame, now_s), msg)] + self.take_outbox()

    # ---------------------------------------------------------------- commands
    def _command(self, command: int, p: tuple, frame: int | None, now_s: float) -> int:
        self.counters.commands += 1
        if command in (mavlink.MAV_CMD_DO_SET_MODE,):
            return self._set_mode(p[1], now_s)
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0):
                self.counters.invalid_fields += 1
                return mavlink.MAV_RESULT_DENIED
            if self.armed != (p[0] == 1.0):
                self.armed = p[0] == 1.0
                self.statustext(mavlink.MAV_SEVERITY_INFO, "Throttle armed" if self.armed else "Throttle disarmed")
            return mavlink.MAV_RESULT_ACCEPTED
        if command in (mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, mavlink.MAV_CMD_DO_CHANGE_SPEED):
            return self._change_speed(command, p)
        if command == mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE:
            return self._change_altitude(p, frame)
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not (math.isfinite(p[0]) and math.isfinite(p[1])):
                self.counters.invalid_fields += 1
                return mavlink.MAV_RESULT_DENIED
            mid, interval_us = int(p[0]), p[1]
            if mid not in _STREAMABLE:
                return mavlink.MAV_RESULT_UNSUPPORTED
            if interval_us == -1:
                self._set_interval(mid, None, now_s)
            elif interval_us == 0:
                self._set_interval(mid, 1.0 / DEFAULT_RATES_HZ[mid] if mid in DEFAULT_RATES_HZ else None, now_s)
            elif interval_us > 0:
                self._set_interval(mid, interval_us * 1e-6, now_s)
            else:
                self.counters.invalid_fields += 1
                return mavlink.MAV_RESULT_DENIED
            return mavlink.MAV_RESULT_ACCEPTED
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            if not math.isfinite(p[0]):
                self.counters.invalid_fields += 1
                return mavlink.MAV_RESULT_DENIED
            msg = self._one_off(int(p[0]), now_s)
            if msg is None:
                return mavlink.MAV_RESULT_UNSUPPORTED
            self._outbox.append(msg)
            return mavlink.MAV_RESULT_ACCEPTED
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._outbox.append(self._autopilot_version())
            return mavlink.MAV_RESULT_ACCEPTED
        if command == mavlink.MAV_CMD_GET_HOME_POSITION:
            self._outbox.append(self._home_position())
            return mavlink.MAV_RESULT_ACCEPTED
        self._count(f"COMMAND {command}")
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _change_speed(self, command: int, p: tuple) -> int:
        speed_type, speed = p[0], p[1]
        if not (math.isfinite(speed_type) and math.isfinite(speed)):
            self.counters.invalid_fields += 1
            return mavlink.MAV_RESULT_DENIED
        if not self.guided:
            self.counters.ignored_not_guided += 1
            return mavlink.MAV_RESULT_FAILED
        if int(speed_type) not in (mavlink.SPEED_TYPE_AIRSPEED,):
            return mavlink.MAV_RESULT_DENIED  # ground speed targets are not simulated
        if command == mavlink.MAV_CMD_DO_CHANGE_SPEED and speed == -1:
            return mavlink.MAV_RESULT_ACCEPTED  # -1: no change
        if speed <= 0:
            self.counters.invalid_fields += 1
            return mavlink.MAV_RESULT_DENIED
        if not self.param("AIRSPEED_MIN") <= speed <= self.param("AIRSPEED_MAX"):
            return mavlink.MAV_RESULT_FAILED
        self.target_airspeed_m_s = float(speed)
        return mavlink.MAV_RESULT_ACCEPTED

    def _change_altitude(self, p: tuple, frame: int | None) -> int:
        altitude = p[6]
        if not math.isfinite(altitude):
            self.counters.invalid_fields += 1
            return mavlink.MAV_RESULT_DENIED
        if not self.guided:
            self.counters.ignored_not_guided += 1
            return mavlink.MAV_RESULT_FAILED
        if frame in (None, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            altitude_amsl = self.origin.altitude_m + altitude
        elif frame in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
            altitude_amsl = altitude
        else:
            return mavlink.MAV_RESULT_DENIED
        if not self.limits.altitude_min_m <= altitude_amsl <= self.limits.altitude_max_m:
            return mavlink.MAV_RESULT_FAILED
        self.target_altitude_m = float(altitude_amsl)
        return mavlink.MAV_RESULT_ACCEPTED

    # ---------------------------------------------------------------- telemetry
    def _set_interval(self, msg_id: int, interval_s: float | None, now_s: float) -> None:
        if interval_s is None:
            self._intervals_s.pop(msg_id, None)
            self._next_due_s.pop(msg_id, None)
        else:
            self._intervals_s[msg_id] = interval_s
            self._next_due_s[msg_id] = now_s

    def interval_s(self, msg_id: int) -> float | None:
        return self._intervals_s.get(msg_id)

    def telemetry(self, now_s: float, snapshot: AircraftSnapshot, force: tuple[int, ...] = ()) -> list:
        """The streamed messages due at ``now_s`` (plus ``force``d ones that are streamed at all)."""
        self.last_snapshot = snapshot
        out = []
        for mid, interval in self._intervals_s.items():
            due = self._next_due_s[mid]
            if now_s + 1e-9 >= due or (mid in force):
                out.append(self._one_off(mid, now_s))
                # keep the schedule on its grid (k * interval), so that rates divide the control period
                self._next_due_s[mid] = (math.floor(now_s / interval + 1e-6) + 1) * interval
        return out + self.take_outbox()

    def heartbeat(self):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.guided:
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif self.mode == MODES["FBWA"]:
            base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif self.mode == MODES["MANUAL"]:
            base |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return self.codec.heartbeat_encode(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           base, self.mode, status)

    def _one_off(self, msg_id: int, now_s: float):
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        return encode_telemetry(self.codec, msg_id, self.last_snapshot, self.origin, now_s, self.system_id)

    def _home_position(self):
        return encode_telemetry(self.codec, mavlink.MAVLINK_MSG_ID_HOME_POSITION, self.last_snapshot, self.origin,
                                0.0, self.system_id)

    def _autopilot_version(self):
        return encode_telemetry(self.codec, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, self.last_snapshot,
                                self.origin, 0.0, self.system_id)
