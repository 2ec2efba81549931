"""One simulated aircraft as an ArduPlane-like MAVLink vehicle: modes, arming, GUIDED, telemetry.

``SimulatedPlane`` holds no socket and no clock. The endpoint feeds it decoded messages with
the simulated time (``handle``), asks it what to fly (``flight_command``) and which telemetry
is due (``telemetry``). Everything it does follows ArduPlane where the controller needs it
(../shared/MAVLINK.md):

- HEARTBEAT as a fixed-wing ArduPilot vehicle (type 1, autopilot 3) with its mode and armed
  state. Modes MANUAL 0, FBWA 5, AUTO 10 (the stored mission, ``bridge.auto_flight``), RTL 11,
  LOITER 12 and GUIDED 15 are simulated; the others get UNSUPPORTED.
- In GUIDED: SET_ATTITUDE_TARGET sets the roll (from the quaternion, clamped to ROLL_LIMIT_DEG);
  MAV_CMD_GUIDED_CHANGE_SPEED and MAV_CMD_DO_CHANGE_SPEED the airspeed (inside AIRSPEED_MIN/MAX,
  else FAILED); MAV_CMD_GUIDED_CHANGE_ALTITUDE the altitude. The attitude override lapses
  GUID_TIMEOUT seconds (simulated) after the last SET_ATTITUDE_TARGET: the aircraft then holds
  its heading, airspeed and altitude, and says so by STATUSTEXT. Outside GUIDED it does the same.
- Every COMMAND_LONG / COMMAND_INT gets a COMMAND_ACK (UNSUPPORTED for unknown commands,
  DENIED for NaN, infinite or impossible parameters): ``bridge.commands``. SET_MODE is
  acknowledged as ArduPilot does.
- Parameters are a real set: changing one changes the flight (``bridge.parameters``).
- Telemetry streams at rates a client sets, each channel its own (``bridge.streams``). It shows what the autopilot
  knows, not the truth: the sensors (``sim.sensors``, parameters SIM_GPS_HZ, SIM_GPS_LAG_MS,
  SIM_GPS_NOISE, SIM_GPS_VNOISE, SIM_ARSPD_RND, SIM_ATT_RND_DEG) stand between the plant and
  every message, and WIND carries the autopilot's own wind estimate (``mission.wind.WindEstimator``
  over each GPS fix's ground velocity and the airspeed and heading of the fix's instant, to
  1 cm/s), as ArduPlane's does.

The aircraft is airborne from the start (a simulator of formation flight, not of take-off);
it starts in MANUAL, disarmed, and arming is a state the vehicle reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType

from bridge.auto_flight import MissionNavigator
from bridge.commands import run_command
from bridge.ftp import ftp_nak
from bridge.mission import MissionStore
from bridge.parameters import ParameterTable, Tunable, param_id
from bridge.steering import circle_roll, course_roll
from bridge.streams import CHANNELS, UDP_CHANNEL, StreamSchedule, due_on_channels, streamed_on
from bridge.telemetry import encode_telemetry
from bridge.tunables import sensor_tunables
from mavlink.attitude import quaternion_to_euler
from mavlink.dialect import mavlink
from mavlink.modes import AUTO, FBWA, GUIDED, LOITER, MANUAL, RTL, mode_name
from mission.geodetic import GeodeticOrigin
from mission.physics import GRAVITY_M_S2, wrap_pi
from mission.sensors import SensorParams
from mission.wind import WindEstimator, from_deg_of, to_centimetres
from sim.sensors import Sensed, SensorModel
from sim.snapshot import AircraftSnapshot

__all__ = ["MODES", "VehicleLimits", "Counters", "SimulatedPlane"]

MODES = MappingProxyType({"MANUAL": MANUAL, "FBWA": FBWA, "GUIDED": GUIDED, "LOITER": LOITER, "RTL": RTL, "AUTO": AUTO})
"""The ArduPlane modes this endpoint simulates."""
_HEADING_HOLD_GAIN_1_S = 0.25  # commanded turn rate per radian of heading error, while holding
_LOITER_ROLL_SHARE = 0.8  # the loiter circle is at least the radius flown at this share of the roll limit
_LOITER_COURSE_GAIN_1_S = 1.0  # extra turn rate per radian between the course and the one aimed at, in a loiter
_WAYPOINT_COURSE_GAIN_1_S = 0.5  # turn rate per radian between the course and the bearing to the waypoint, in AUTO
_ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE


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
                 airspeed_range_m_s: tuple[float, float] | None = None, sensors: SensorModel | None = None) -> None:
        if not (math.isfinite(guided_timeout_s) and guided_timeout_s > 0):
            raise ValueError(f"guided_timeout_s must be > 0, got {guided_timeout_s!r}")
        self.system_id = system_id
        self.codec = codec
        self.origin = origin
        self.limits = limits
        self.mode = MANUAL
        self.armed = False
        self.counters = Counters()
        self.parameters = ParameterTable()
        self.parameters.add("GUID_TIMEOUT", guided_timeout_s, 0.1, 60.0)
        v_min, v_max = airspeed_range_m_s or (limits.airspeed_min_m_s, limits.airspeed_max_m_s)
        if not limits.airspeed_min_m_s <= v_min < v_max <= limits.airspeed_max_m_s:
            raise ValueError(f"airspeed range {v_min}..{v_max} m/s is outside the limits {limits}")
        self.parameters.add("AIRSPEED_MIN", v_min, limits.airspeed_min_m_s, limits.airspeed_max_m_s)
        self.parameters.add("AIRSPEED_MAX", v_max, limits.airspeed_min_m_s, limits.airspeed_max_m_s)
        self.parameters.add("ROLL_LIMIT_DEG", limits.roll_max_deg, 1.0, limits.roll_max_deg)
        self.parameters.add("WP_LOITER_RAD", 60.0, 1.0, 32767.0)  # ArduPlane's default; a jet flies a wider circle
        self.parameters.add("WP_RADIUS", 90.0, 1.0, 32767.0)  # ArduPlane's default: a waypoint is reached within it
        self.sensors = sensors if sensors is not None else SensorModel(SensorParams(), 0)
        for t in (*tunables, *sensor_tunables(self.sensors)):
            self.parameters.add(t.name, t.read(), t.minimum, t.maximum, t.write)
        self.wind_estimator = WindEstimator()
        self.sensed = Sensed(initial, None)
        """What the autopilot knows now: the telemetry's content."""
        self.sensed_at_s: float | None = None
        """When ``sensed`` was sampled (None: not yet, by ``telemetry``)."""
        self.traffic: list = []
        """The other aircraft as an ADS-B receiver would hear them: their ADSB_VEHICLE messages
        (``bridge.telemetry.encode_traffic``), set by the world."""
        self.target_airspeed_m_s = self._clamp_airspeed(initial.airspeed_m_s)
        self.target_altitude_m = initial.altitude_m
        self.target_roll_rad = 0.0
        self.min_ground_speed_m_s = 0.0
        """DO_CHANGE_SPEED's ground speed (ArduPlane's MIN_GNDSPD); in still air a floor under the airspeed."""
        self.hold_heading_rad = initial.yaw_rad
        self.loiter_center_ne: tuple[float, float] | None = None
        """Where LOITER, RTL (home) and GUIDED after its timeout circle; None: fly the held heading."""
        self.override_until_s = -math.inf  # GUIDED roll override valid until this simulated time
        self.holding = True
        self.abandoned = False
        """GUIDED, but its override lapsed after GUID_TIMEOUT (its controller is silent): the world stops waiting
        for it until a SET_ATTITUDE_TARGET comes again."""
        self.answered_ms: int | None = None  # time_boot_ms of the last SET_ATTITUDE_TARGET
        self.last_snapshot = initial
        self.channel_streams = {channel: StreamSchedule() for channel in CHANNELS}
        """What each channel (``bridge.streams.CHANNELS``) streams, and when."""
        self.command_channel = UDP_CHANNEL
        """The channel of the message being handled (its stream requests change that channel's schedule)."""
        self.navigator = MissionNavigator(origin)
        """AUTO's progress through ``mission`` (MISSION_CURRENT)."""
        self.mission = MissionStore(int(round(origin.latitude_deg * 1e7)), int(round(origin.longitude_deg * 1e7)),
                                    origin.altitude_m)
        self._outbox: list = []

    # ---------------------------------------------------------------- parameters
    def param(self, name: str) -> float:
        """The value in force of parameter ``name``."""
        return self.parameters.value(name)

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter for real; False (and nothing changed) when the value is not allowed."""
        if not self.parameters.allows(name, value) or self._empties_airspeed_range(name, value):
            self.counters.bad_param_sets += 1
            return False
        try:
            self.parameters.assign(name, value)
        except ValueError:  # the plant or the sensors refused it (SIM_GPS_HZ 0.05: between ideal and 0.1 Hz)
            self.counters.bad_param_sets += 1
            return False
        self.target_airspeed_m_s = self._clamp_airspeed(self.target_airspeed_m_s)
        return True

    def _empties_airspeed_range(self, name: str, value: float) -> bool:
        """Whether setting ``name`` to ``value`` would leave AIRSPEED_MIN at or above AIRSPEED_MAX."""
        return ((name == "AIRSPEED_MIN" and value >= self.param("AIRSPEED_MAX"))
                or (name == "AIRSPEED_MAX" and value <= self.param("AIRSPEED_MIN")))

    # ---------------------------------------------------------------- state
    def count(self, kind: str) -> None:
        """Count one message or command of ``kind`` that the vehicle does not handle."""
        self.counters.by_kind[kind] = self.counters.by_kind.get(kind, 0) + 1

    def _clamp_airspeed(self, v: float) -> float:
        return min(max(v, self.param("AIRSPEED_MIN")), self.param("AIRSPEED_MAX"))

    def _clamp_roll(self, roll: float) -> float:
        limit = self.roll_limit_rad
        return max(-limit, min(limit, roll))

    @property
    def roll_limit_rad(self) -> float:
        """The roll limit in force (parameter ROLL_LIMIT_DEG)."""
        return math.radians(self.param("ROLL_LIMIT_DEG"))

    @property
    def guided(self) -> bool:
        """Whether the vehicle is in GUIDED."""
        return self.mode == GUIDED

    def statustext(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT (cut to MAVLink's 50 characters)."""
        self.queue(self.codec.statustext_encode(severity, text[:50].encode("ascii", "replace")))

    def queue(self, msg) -> None:
        """Queue ``msg`` to go out with the next replies or telemetry."""
        self._outbox.append(msg)

    def take_outbox(self) -> list:
        """The queued messages, oldest first; the outbox is empty afterwards."""
        out, self._outbox = self._outbox, []
        return out

    def _ack(self, command: int, result: int, msg) -> object:
        if result != mavlink.MAV_RESULT_ACCEPTED:
            self.counters.nacked_commands += 1
        return self.codec.command_ack_encode(command, result, 0, 0, *_sender(msg))

    def _for_me(self, msg) -> bool:
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.system_id):
            self.counters.other_system += 1
            return False
        return True

    def request_mode(self, custom_mode: float) -> int:
        """Switch to ArduPlane mode number ``custom_mode``; returns the MAV_RESULT (UNSUPPORTED if not simulated)."""
        if not math.isfinite(custom_mode) or custom_mode != int(custom_mode):
            return mavlink.MAV_RESULT_DENIED
        mode = int(custom_mode)
        if mode not in MODES.values():
            return mavlink.MAV_RESULT_UNSUPPORTED
        if mode != self.mode:
            self.mode = mode
            self._start_hold(announce=False)
            snap = self.last_snapshot
            self.loiter_center_ne = {LOITER: (snap.north_m, snap.east_m), RTL: (0.0, 0.0)}.get(mode)  # home: the origin
            self.statustext(mavlink.MAV_SEVERITY_INFO, f"Mode {mode_name(mode)}")
            if mode == AUTO:
                self.navigator.start(self.mission.items, self.navigator.current)
        return mavlink.MAV_RESULT_ACCEPTED

    def _start_hold(self, announce: bool) -> None:
        self.holding = True
        self.override_until_s = -math.inf
        snap = self.last_snapshot
        self.hold_heading_rad = snap.yaw_rad
        if announce:  # GUIDED without a command for GUID_TIMEOUT: loiter about where it is, as ArduPlane does
            self.counters.guided_timeouts += 1
            self.abandoned = True
            self.loiter_center_ne = (snap.north_m, snap.east_m)
            self.statustext(mavlink.MAV_SEVERITY_WARNING,
                            f"Guided timeout: loiter {self.loiter_radius_m(snap.airspeed_m_s):.0f}m "
                            f"{self.target_airspeed_m_s:.0f}m/s {self.target_altitude_m:.0f}m")

    # ---------------------------------------------------------------- what to fly
    def flight_command(self, now_s: float, snapshot: AircraftSnapshot) -> tuple[float, float, float]:
        """(airspeed_m_s, roll_rad, altitude_m) for the inner loop at ``now_s``."""
        self.last_snapshot = snapshot
        if self.guided and not self.holding and now_s > self.override_until_s:
            self._start_hold(announce=True)
        if self.mode == AUTO:
            self._fly_mission(snapshot)
        if self.guided and not self.holding:
            roll = self.target_roll_rad
        elif self.mode == AUTO and self.loiter_center_ne is None:
            roll = course_roll(snapshot, self._mission_bearing(snapshot), _WAYPOINT_COURSE_GAIN_1_S)
        elif self.loiter_center_ne is not None:
            roll = circle_roll(snapshot, self.loiter_center_ne, self.loiter_radius_m(snapshot.airspeed_m_s),
                               _LOITER_COURSE_GAIN_1_S)
        else:  # hold the heading: a coordinated turn at a rate proportional to the heading error
            error = wrap_pi(self.hold_heading_rad - snapshot.yaw_rad)
            rate = _HEADING_HOLD_GAIN_1_S * error
            roll = math.atan(rate * max(snapshot.airspeed_m_s, 1.0) / GRAVITY_M_S2)
        ground_speed = math.hypot(snapshot.velocity_north_m_s, snapshot.velocity_east_m_s)
        shortfall = self.min_ground_speed_m_s - ground_speed  # MIN_GNDSPD: the airspeed it takes, into a headwind too
        airspeed = max(self.target_airspeed_m_s, snapshot.airspeed_m_s + shortfall) if self.min_ground_speed_m_s > 0 \
            else self.target_airspeed_m_s
        return self._clamp_airspeed(airspeed), self._clamp_roll(roll), self.target_altitude_m

    def steady_until_s(self) -> float:
        """Up to when (simulated) ``flight_command`` gives the command it gives now whatever the aircraft does, while
        nothing is received: in GUIDED, not holding, no waypoints, no ground-speed floor, up to the GUIDED timeout;
        otherwise -inf (the command follows the aircraft: loiter, heading hold, a mission, MIN_GNDSPD)."""
        if self.guided and not self.holding and self.mode != AUTO and self.min_ground_speed_m_s <= 0:
            return self.override_until_s
        return -math.inf

    def _fly_mission(self, snapshot: AircraftSnapshot) -> None:
        """AUTO's bookkeeping each frame: waypoints reached, the altitude of the current one, the end in RTL."""
        items = self.mission.items
        seq = self.navigator.reached(items, snapshot.north_m, snapshot.east_m, self.param("WP_RADIUS"))
        if seq is not None:
            self.queue(self.codec.mission_item_reached_encode(seq))
            self.statustext(mavlink.MAV_SEVERITY_INFO, f"Reached waypoint #{seq}")
            self.queue(self.mission_current_message())
        target = self.navigator.target(items)
        if target is None:
            self.statustext(mavlink.MAV_SEVERITY_INFO, "Mission complete, changing mode to RTL")
            self.request_mode(RTL)
            return
        if target.altitude_m is not None:
            self.target_altitude_m = min(max(target.altitude_m, self.limits.altitude_min_m), self.limits.altitude_max_m)
        if target.loiter and math.hypot(snapshot.north_m - target.north_m,
                                        snapshot.east_m - target.east_m) < 2 * self.loiter_radius_m(snapshot.airspeed_m_s):
            self.loiter_center_ne = (target.north_m, target.east_m)
        elif not target.loiter:
            self.loiter_center_ne = None

    def _mission_bearing(self, snapshot: AircraftSnapshot) -> float:
        target = self.navigator.target(self.mission.items)
        return math.atan2(target.east_m - snapshot.east_m, target.north_m - snapshot.north_m)

    def mission_current_message(self):
        """MISSION_CURRENT: the item being flown, the mission's size, and whether AUTO is flying it."""
        total = len(self.mission.items)
        state = (mavlink.MISSION_STATE_ACTIVE if self.mode == AUTO else mavlink.MISSION_STATE_NOT_STARTED) if total > 1 \
            else mavlink.MISSION_STATE_NO_MISSION
        return self.codec.mission_current_encode(min(self.navigator.current, max(total - 1, 0)), total, state,
                                                 int(self.mode == AUTO))

    def loiter_radius_m(self, airspeed_m_s: float) -> float:
        """The circle flown: WP_LOITER_RAD, or the radius of a turn at 80 % of the roll limit if that is wider."""
        tightest = max(airspeed_m_s, 1.0) ** 2 / (GRAVITY_M_S2 * math.tan(_LOITER_ROLL_SHARE * self.roll_limit_rad))
        return max(self.param("WP_LOITER_RAD"), tightest)

    # ---------------------------------------------------------------- incoming
    @property
    def streams(self) -> StreamSchedule:
        """The UDP channel's streams (the channel the agents and ``udp:`` clients use)."""
        return self.channel_streams[UDP_CHANNEL]

    @property
    def command_streams(self) -> StreamSchedule:
        """The streams of the channel the message being handled came in on."""
        return self.channel_streams[self.command_channel]

    def handle(self, msg, now_s: float, channel: str = UDP_CHANNEL) -> list:
        """React to one decoded message, come in on ``channel``, at simulated ``now_s``; returns the replies."""
        self.counters.messages += 1
        kind = msg.get_type()
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is None:
            self.count(kind)
            return []
        if not self._for_me(msg):
            return []
        self.command_channel = channel
        try:
            return handler(msg, now_s) or []
        finally:
            self.command_channel = UDP_CHANNEL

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
        self.target_roll_rad = self._clamp_roll(roll)
        self.override_until_s = now_s + self.param("GUID_TIMEOUT")
        self.answered_ms = int(msg.time_boot_ms)
        if self.holding:
            self.holding = False
        self.abandoned = False
        return []

    def _on_set_mode(self, msg, now_s):
        return [self._ack(mavlink.MAVLINK_MSG_ID_SET_MODE, self.request_mode(float(msg.custom_mode)), msg)]

    def _on_request_data_stream(self, msg, now_s):
        self.command_streams.request_data_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop, now_s)
        return []

    def _on_param_request_list(self, msg, now_s):
        return [self.parameters.encode(self.codec, name) for name in self.parameters.names()]

    def _on_param_request_read(self, msg, now_s):
        name = param_id(msg)
        names = self.parameters.names()
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                self.count("PARAM_REQUEST_READ bad index")
                return []
            name = names[msg.param_index]
        if name not in self.parameters:
            self.count("PARAM_REQUEST_READ unknown")
            return []
        return [self.parameters.encode(self.codec, name)]

    def _on_param_set(self, msg, now_s):
        name = param_id(msg)
        if name not in self.parameters:
            self.counters.bad_param_sets += 1
            return []
        self.set_param(name, float(msg.param_value))
        return [self.parameters.encode(self.codec, name)]  # the value in force, changed or not, as ArduPilot answers

    def _on_mission_request_list(self, msg, now_s):
        return [self.mission.count(self.codec, msg.mission_type, _sender(msg))]

    def _on_mission_request_int(self, msg, now_s):
        return [self.mission.item(self.codec, msg.seq, msg.mission_type, _sender(msg))]

    def _on_mission_request(self, msg, now_s):  # the older request, answered with MISSION_ITEM_INT as ArduPilot does
        return [self.mission.item(self.codec, msg.seq, msg.mission_type, _sender(msg))]

    def _on_mission_count(self, msg, now_s):
        return [self.mission.begin_upload(self.codec, msg.count, msg.mission_type, _sender(msg))]

    def _on_mission_item_int(self, msg, now_s):
        reply = self.mission.take_item(self.codec, msg, _sender(msg))
        return [reply] if reply is not None else []

    def _on_mission_item(self, msg, now_s):
        return self._on_mission_item_int(msg, now_s)

    def _on_mission_clear_all(self, msg, now_s):
        return [self.mission.clear(self.codec, msg.mission_type, _sender(msg))]

    def _on_mission_set_current(self, msg, now_s):
        if not 0 <= msg.seq < len(self.mission.items):
            return [self.codec.statustext_encode(mavlink.MAV_SEVERITY_WARNING, b"Mission set current: no such item")]
        self.navigator.start(self.mission.items, msg.seq)
        return [self.mission_current_message()]

    def _on_mission_ack(self, msg, now_s):
        return []  # the station's end of a download

    def _on_file_transfer_protocol(self, msg, now_s):
        """MAVLink FTP: every request answered with a NAK (no file system here), so a ground station falls back to
        the parameter and mission protocols at once instead of waiting for its FTP timeouts."""
        reply = ftp_nak(bytes(msg.payload))
        if reply is None:
            self.count("FILE_TRANSFER_PROTOCOL malformed")
            return []
        return [self.codec.file_transfer_protocol_encode(0, *_sender(msg), reply)]

    def _on_command_long(self, msg, now_s):
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return [self._ack(msg.command, run_command(self, msg.command, params, None, now_s), msg)] + self.take_outbox()

    def _on_command_int(self, msg, now_s):
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        return [self._ack(msg.command, run_command(self, msg.command, params, msg.frame, now_s), msg)] + self.take_outbox()

    # ---------------------------------------------------------------- telemetry
    def telemetry(self, now_s: float, snapshot: AircraftSnapshot, force: tuple[int, ...] = ()) -> list:
        """The messages the UDP channel streams at ``now_s`` (plus ``force``d ones that it streams at all), and what
        is queued: ``telemetry_by_channel`` for that channel alone."""
        return [msg for msg, _ in self.telemetry_by_channel(now_s, snapshot, force, (UDP_CHANNEL,))]

    def telemetry_by_channel(self, now_s: float, snapshot: AircraftSnapshot, force: tuple[int, ...] = (),
                             channels: tuple[str, ...] = (UDP_CHANNEL,),
                             sense_again: bool = True,
                             traffic_apart: list | None = None) -> list[tuple[object, frozenset | None]]:
        """(message, the channels it goes to) for what ``channels`` stream at ``now_s`` (plus ``force``d ones that
        they stream at all) of the aircraft whose true state is ``snapshot``, as its sensors show it; then what is
        queued, for every channel (None). A message due on several channels is made once. ``traffic_apart``: the
        ADS-B reports due (``traffic``) go there instead, (message, channels) too (the world sends them once every
        vehicle has its state).

        ``sense_again`` False: if the last telemetry was of ``now_s`` too, what was sensed then is shown again
        rather than the sensors sampled anew (the world's start, which repeats the held t = 0: see
        ``bridge.world``)."""
        self.last_snapshot = snapshot
        if sense_again or self.sensed_at_s != now_s:
            self.sensed = self.sensors.observe(now_s, snapshot)
            self.sensed_at_s = now_s
            self.wind_estimator.fuse_fix(self.sensed.fix)
        out = []
        for mid, to in due_on_channels(self.channel_streams, channels, now_s, force):
            if mid != mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE:
                out.append((self.message(mid, now_s), to))
            else:
                (out if traffic_apart is None else traffic_apart).extend((msg, to) for msg in self.traffic)
        return out + [(msg, None) for msg in self.take_outbox()]

    def sensed_again(self, msg_ids: tuple[int, ...], channels: tuple[str, ...] = (UDP_CHANNEL,)) \
            -> list[tuple[object, frozenset]]:
        """(message, channels) for those of ``msg_ids`` that ``channels`` stream, from the last telemetry's sensed
        state, encoded again: nothing sampled, nothing estimated (empty before the first ``telemetry``)."""
        if self.sensed_at_s is None:
            return []
        pairs = ((mid, streamed_on(self.channel_streams, mid, channels)) for mid in msg_ids)
        return [(self.message(mid, self.sensed_at_s), to) for mid, to in pairs if to]

    def heartbeat(self):
        """HEARTBEAT as ArduPlane sends it: fixed wing, ArduPilot, mode number, mode flags, armed state."""
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.guided:
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif self.mode == FBWA:
            base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif self.mode == MANUAL:
            base |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return self.codec.heartbeat_encode(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           base, self.mode, status)

    def message(self, msg_id: int, now_s: float):
        """Message ``msg_id`` describing the vehicle at ``now_s`` (None if it is not one the vehicle sends)."""
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        if msg_id == mavlink.MAVLINK_MSG_ID_WIND:
            return self.wind_message()
        if msg_id == mavlink.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self.mission_current_message()
        return encode_telemetry(self.codec, msg_id, self.sensed.snapshot, self.origin, now_s, self.system_id,
                                self.sensed.fix)

    def wind_estimate_ne(self) -> tuple[float, float]:
        """The autopilot's (north, east) wind estimate, to 1 cm/s (finer means nothing; still air reads exactly 0)."""
        return to_centimetres(self.wind_estimator.estimate_ne)

    def wind_message(self):
        """WIND (ardupilotmega) as ArduPlane sends it: where the wind comes from (deg), its speed, vertical speed."""
        w_n, w_e = self.wind_estimate_ne()
        speed = math.hypot(w_n, w_e)
        return self.codec.wind_encode(from_deg_of((w_n, w_e)) if speed > 0 else 0.0, speed, 0.0)


def _sender(msg) -> tuple[int, int]:
    """(system, component) of ``msg``'s sender: where an answer goes."""
    return msg.get_srcSystem(), msg.get_srcComponent()
