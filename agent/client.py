"""One NMPC agent: flies one vehicle over MAVLink, as it would fly ArduPlane in GUIDED.

The agent connects with pymavlink (any URL mavutil takes: ``udpin:``, ``udpout:``, ``tcp:``,
a serial port), waits for its vehicle's heartbeat, asks for GLOBAL_POSITION_INT and ATTITUDE
at the control rate, switches to GUIDED (and arms if asked). Then, each time a state newer
than one control period arrives, it:

1. builds the state in the formation's common frame: north/east from GLOBAL_POSITION_INT's
   latitude/longitude about the scenario's geodetic origin (``mission.geodetic``, never the
   vehicle's own local origin), heading and roll from ATTITUDE within 100 ms of it,
   speed from GLOBAL_POSITION_INT's velocity;
2. takes in the neighbours' predictions that the delayed exchange releases at that time;
3. solves, publishes its prediction, and sends MAV_CMD_GUIDED_CHANGE_SPEED (when the
   airspeed command changed) and SET_ATTITUDE_TARGET (roll; type_mask 0b01000111, body rates
   and throttle ignored) whose ``time_boot_ms`` is that of the state it answers: the
   lockstep handshake of the project's bridge, harmless to ArduPlane.

In free run a state is not answered when a newer one is already waiting (an agent that fell
behind answers the newest state, not each one it missed, one too late after the other).

If the vehicle stops sending telemetry for ``telemetry_timeout_s``, the agent stops
commanding, says so, and exits with status 3 (ArduPlane's GUID_TIMEOUT then takes over).
"""

from __future__ import annotations

import csv
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from agent.neighbour_link import NeighbourLink
from agent.reach import far_neighbours
from agent.telemetry_state import TelemetryPairs, state_from_telemetry
from agent.traffic import TRAFFIC_INTERVAL_S, TrafficTable, stand_in_delay_s
from controller import FormationNmpc
from mavlink.connection import close_connection, mavutil, sent_together
from mavlink.dialect import AUTOPILOT_COMPONENT, ONBOARD_COMPONENT, mavlink
from mavlink.light_reader import LightReader
from mavlink.modes import GUIDED
from mavlink.signing import enable_signing
from mission.geodetic import GeodeticOrigin
from mission.wind import WindEstimator, to_centimetres, wind_ne_from

__all__ = ["AgentConfig", "AgentOutcome", "run_agent", "AGENT_LOG_COLUMNS",
           "EXIT_NO_VEHICLE", "EXIT_TELEMETRY_LOST"]

MASK_ROLL_ONLY = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                  | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                  | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
                  | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
EXIT_NO_VEHICLE = 4
EXIT_TELEMETRY_LOST = 3
AGENT_LOG_COLUMNS = ("time_s", "time_boot_ms", "north_m", "east_m", "psi_rad", "v_m_s", "roll_rad", "v_cmd_m_s",
                     "roll_cmd_rad", "north_des_m", "east_des_m", "distance_error_m", "not_avoiding_obstacle",
                     "error_cm", "solve_time_ms", "solver_ok", "avoiding_obstacle", "avoiding_collision",
                     "neighbours_heard", "solver_status", "wind_north_m_s", "wind_east_m_s")


@dataclass(frozen=True)
class AgentConfig:
    """What one agent flies, over which link, for how long, and how patient it is with the vehicle."""

    vehicle_id: int
    """0-based; the vehicle's MAVLink system id is vehicle_id + 1."""
    mavlink_url: str
    origin: GeodeticOrigin
    duration_s: float
    arm: bool = False
    telemetry_timeout_s: float = 3.0
    heartbeat_timeout_s: float = 30.0
    mission_start_ms: int = 0
    """time_boot_ms of mission time 0 (0 for the project's bridge, whose clock is the mission's)."""
    log_path: Path | None = None
    signing_key: bytes | None = None

    def __post_init__(self) -> None:
        if self.vehicle_id < 0:
            raise ValueError(f"vehicle_id must be >= 0, got {self.vehicle_id}")
        for name in ("duration_s", "telemetry_timeout_s", "heartbeat_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"AgentConfig.{name} must be > 0, got {value!r}")

    @property
    def system_id(self) -> int:
        """The vehicle's MAVLink system id (the agent sends with the same one)."""
        return self.vehicle_id + 1


@dataclass(frozen=True)
class AgentOutcome:
    """How a flight ended: the process exit code, the control steps flown, and why."""

    exit_code: int
    steps: int
    reason: str


class _Log:
    def __init__(self, path: Path | None) -> None:
        self._file = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(path, "w", newline="", encoding="utf-8")
            self._writer = csv.writer(self._file)
            self._writer.writerow(AGENT_LOG_COLUMNS)

    def row(self, values) -> None:
        if self._file is not None:
            self._writer.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in values])
            self._file.flush()  # a row a step: what an agent killed mid-flight logged is kept

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


def _say(stream: TextIO, config: AgentConfig, text: str) -> None:
    print(f"UAV{config.system_id}: {text}", file=stream, flush=True)


def run_agent(config: AgentConfig, nmpc: FormationNmpc, link: NeighbourLink, stream: TextIO = sys.stdout) -> AgentOutcome:
    """Fly ``config.vehicle_id`` until mission time ``duration_s``; returns how it ended."""
    conn = mavutil.mavlink_connection(config.mavlink_url, source_system=config.system_id,
                                      source_component=ONBOARD_COMPONENT, autoreconnect=False)
    if config.signing_key is not None:
        enable_signing(conn.mav, config.signing_key)
    log = _Log(config.log_path)
    try:
        return _fly(config, nmpc, link, conn, log, stream)
    finally:
        log.close()
        close_connection(conn)


UNREAD_STREAMS = (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
                  mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT)
"""What ArduPlane streams by default and the agent never reads: turned off on the agent's channel (10 of the 21
messages a second that each vehicle sent the agent; the tlog readers' HEARTBEAT, SYSTEM_TIME, HOME_POSITION and
EXTENDED_SYS_STATE stay)."""

LIGHT_MESSAGES = (mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                  mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_VFR_HUD, mavlink.MAVLINK_MSG_ID_WIND)
"""What the agent reads most (the N - 1 ADS-B reports, the state every period), decoded lightly
(``mavlink.light_reader``)."""


def _vehicle_message(messages, config: AgentConfig, timeout_s: float, types=None):
    """The next message from the vehicle within ``timeout_s`` (None: nothing, another system's, or bad data)."""
    msg = messages.recv_match(type=types, blocking=True, timeout=timeout_s)
    if msg is None or msg.get_srcSystem() != config.system_id or msg.get_type() == "BAD_DATA":
        return None
    return msg


class _Pilot:
    """One agent's flight: finds the vehicle, puts it in GUIDED, then runs one control step per new state."""

    def __init__(self, config: AgentConfig, nmpc: FormationNmpc, link: NeighbourLink, conn, log: _Log,
                 stream: TextIO) -> None:
        self.config = config
        self.nmpc = nmpc
        self.link = link
        self.conn = conn
        self.log = log
        self.stream = stream
        self.ts = nmpc.settings.sample_time_s
        self.target = (config.system_id, AUTOPILOT_COMPONENT)
        self.messages = LightReader(conn, LIGHT_MESSAGES)
        """The vehicle's messages, those the agent reads most decoded without pymavlink's parser (over UDP)."""
        self.telemetry = TelemetryPairs()
        self.next_step_ms: int | None = None
        self.last_state_wall = 0.0
        self.last_beat = 0.0
        self.last_speed_cmd: float | None = None
        self.psi: float | None = None
        self.autopilot_wind_ne: tuple[float, float] | None = None
        """The vehicle's own wind estimate (its WIND message), once one has come."""
        self.own_wind = WindEstimator()
        """The agent's estimate from ground velocity, airspeed and heading, while no WIND comes."""
        self.airspeed_m_s: float | None = None
        self.traffic = TrafficTable(config.vehicle_id, getattr(link, "vehicles", None) or 0, config.origin)
        """The other aircraft as the vehicle's ADS-B receiver reports them: stand-ins for silent neighbours."""
        self.last_vehicle_ms: int | None = None
        self.traffic_wanted = False
        """Whether ADSB_VEHICLE is asked for now (``_want_traffic``)."""
        self.steps = 0
        self.nacks = 0
        self.stale_states = 0
        """States not answered because a newer one was already waiting (free run, an agent behind its vehicle)."""
        self._ahead: list = []
        """The vehicle's messages read ahead (``_newer_state_waiting``), handled before anything read after them."""

    def say(self, text: str) -> None:
        """One line on the agent's stream, prefixed with the vehicle's name."""
        _say(self.stream, self.config, text)

    # ------------------------------------------------------------ before flying
    def wait_for_vehicle(self):
        """The vehicle's first HEARTBEAT, or None after ``heartbeat_timeout_s``."""
        config = self.config
        end = time.monotonic() + config.heartbeat_timeout_s
        heartbeat = None
        while heartbeat is None and time.monotonic() < end:
            heartbeat = _vehicle_message(self.messages, config, 0.5, "HEARTBEAT")
        if heartbeat is None:
            self.say(f"no heartbeat from system {config.system_id} on {config.mavlink_url} in "
                     f"{config.heartbeat_timeout_s:g} s")
            return None
        self.say(f"vehicle found on {config.mavlink_url} (type {heartbeat.type}, autopilot {heartbeat.autopilot})")
        return heartbeat

    def request_state_streams(self) -> None:
        """GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD (airspeed) and WIND at the control rate (SET_MESSAGE_INTERVAL);
        ``UNREAD_STREAMS`` off, on this link only (the vehicle's other channels keep theirs)."""
        for msg_id in (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_ATTITUDE,
                       mavlink.MAVLINK_MSG_ID_VFR_HUD, mavlink.MAVLINK_MSG_ID_WIND):
            self._set_interval(msg_id, self.ts * 1e6)
        for msg_id in UNREAD_STREAMS:
            self._set_interval(msg_id, -1)

    def _set_interval(self, msg_id: int, interval_us: float) -> None:
        self.conn.mav.command_long_send(*self.target, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, interval_us,
                                        0, 0, 0, 0, 0)

    def _want_traffic(self, wanted: bool) -> None:
        """ADSB_VEHICLE (the others' positions: N - 1 messages each time) at 1 Hz while the stand-ins need it (a
        neighbour that may come within reach silent, or about to time out: ``TrafficTable.needed``), off otherwise.
        Every agent taking every other aircraft's report each second was N squared messages that the world encoded
        and the agents parsed, for nothing while all are heard (20 aircraft over MAVLink: a flight of 7.2-8.3 s took
        6.7 s without them)."""
        if wanted != self.traffic_wanted:
            self._set_interval(mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, TRAFFIC_INTERVAL_S * 1e6 if wanted else -1)
            self.traffic_wanted = wanted

    def enter_guided(self, heartbeat) -> bool:
        """Ask for GUIDED once a second until a HEARTBEAT or the SET_MODE ACK confirms it; False after 10 s."""
        config, conn = self.config, self.conn
        mode_end = time.monotonic() + 10.0
        in_guided = heartbeat.custom_mode == GUIDED
        while not in_guided:
            if time.monotonic() > mode_end:
                self.say("the vehicle did not switch to GUIDED in 10 s")
                return False
            conn.mav.set_mode_send(config.system_id, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
            wait = time.monotonic() + 1.0
            while not in_guided and time.monotonic() < wait:
                msg = _vehicle_message(self.messages, config, 0.1)
                self.telemetry.keep(msg)  # the first state may come before the confirmation: keep it
                if msg is None:
                    continue
                if msg.get_type() == "HEARTBEAT":
                    in_guided = msg.custom_mode == GUIDED
                elif msg.get_type() == "COMMAND_ACK" and msg.command == mavlink.MAVLINK_MSG_ID_SET_MODE:
                    in_guided = msg.result == mavlink.MAV_RESULT_ACCEPTED
        return True

    def arm_if_asked(self) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM (arm) when the configuration asks for it."""
        if self.config.arm:
            self.conn.mav.command_long_send(*self.target, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)

    # ------------------------------------------------------------ flying
    def fly(self) -> AgentOutcome:
        """Run one control step per paired state a control period newer than the last, until the mission ends."""
        self.last_state_wall = time.monotonic()
        while True:
            lost = self._keep_link()
            if lost is not None:
                return lost
            msg = self._ahead.pop(0) if self._ahead else _vehicle_message(self.messages, self.config, 0.1)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "COMMAND_ACK" and msg.result != mavlink.MAV_RESULT_ACCEPTED:
                self._refused(msg)
                continue
            if kind == "WIND":
                self._take_wind(msg)
                continue
            if kind == "VFR_HUD":
                self.airspeed_m_s = float(msg.airspeed) if math.isfinite(msg.airspeed) else None
                continue
            if kind == "ADSB_VEHICLE":
                if self.last_vehicle_ms is not None:
                    self.traffic.take(msg, (self.last_vehicle_ms - self.config.mission_start_ms) * 1e-3)
                continue
            if kind == "GLOBAL_POSITION_INT":
                self.last_vehicle_ms = int(msg.time_boot_ms)
            if kind not in ("GLOBAL_POSITION_INT", "ATTITUDE"):
                continue
            self.telemetry.keep(msg)
            pair = self.telemetry.take_pair()
            if pair is None:
                continue
            self.last_state_wall = time.monotonic()
            t_ms, g, a = pair
            if self.next_step_ms is not None and t_ms < self.next_step_ms - 1:
                continue
            if not self.link.lockstep and self._newer_state_waiting(t_ms):
                self.stale_states += 1  # behind the vehicle: the newer state is answered instead
                continue
            outcome = self._control_step(t_ms, g, a)
            if outcome is not None:
                return outcome

    def _newer_state_waiting(self, t_ms: int, most: int = 1000) -> bool:
        """Whether the vehicle's messages waiting unread (read now into ``_ahead``, to be handled next, in order)
        hold a state newer than ``t_ms``.

        In free run an agent that fell behind (a step that took longer than the period, on a
        machine short of CPU) found the states of the periods since queued in its socket, and
        answered them one by one, each too late: at 50 aircraft and ``--speedup 4`` its answers
        lagged the vehicle by up to 7.5 s (15 periods) for the rest of the flight. An autopilot's
        outer loop flies the newest state instead. In lockstep no newer state can wait (the
        world waits for the answer), so this is asked in free run only.
        """
        for _ in range(most):
            msg = self.messages.recv_match(blocking=False)
            if msg is None:
                break
            if msg.get_srcSystem() == self.config.system_id and msg.get_type() != "BAD_DATA":
                self._ahead.append(msg)
        waiting = TelemetryPairs()
        for msg in self._ahead:
            waiting.keep(msg)
        newer = waiting.take_pair()
        return newer is not None and newer[0] > t_ms

    def _keep_link(self) -> AgentOutcome | None:
        """Our 1 Hz HEARTBEAT; the outcome when the vehicle's telemetry has stopped for ``telemetry_timeout_s``."""
        now = time.monotonic()
        if now - self.last_beat >= 1.0:
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                         mavlink.MAV_STATE_ACTIVE)
            self.last_beat = now
        # before the first step the world may hold t = 0 for the last agents (its vehicles in GUIDED send heartbeats
        # only, ``bridge.world``): the first state may take as long as the vehicle's first heartbeat may
        timeout = self.config.telemetry_timeout_s if self.next_step_ms is not None else self.config.heartbeat_timeout_s
        if now - self.last_state_wall > timeout and not self._telemetry_waiting():
            self.say(f"no telemetry from the vehicle for {timeout:g} s: "
                     f"stopped commanding after {self.steps} steps")
            return AgentOutcome(EXIT_TELEMETRY_LOST, self.steps, "telemetry lost")
        return None

    def _telemetry_waiting(self, most: int = 10_000) -> bool:
        """Whether state telemetry from the vehicle is waiting unread (kept if so), with the clock restarted.

        Checked before declaring the link lost: an agent paused (SIGSTOP, a stalled host) finds
        its socket full when it runs again, and the vehicle did not stop sending meanwhile. A
        state already read ahead (``_ahead``, free run) and not yet handled is waiting too: at 50
        aircraft and ``--speedup 4`` on a slow hour, an agent working through 958 messages read
        ahead (784 of them ADSB_VEHICLE) took over 3 s to reach the 30 states among them, found its
        socket empty, declared the link lost, and the run failed.
        """
        if any(msg.get_type() in ("GLOBAL_POSITION_INT", "ATTITUDE") for msg in self._ahead):
            self.last_state_wall = time.monotonic()
            return True
        found = False
        for _ in range(most):
            msg = self.messages.recv_match(blocking=False)
            if msg is None:
                break
            if msg.get_srcSystem() == self.config.system_id and msg.get_type() in ("GLOBAL_POSITION_INT", "ATTITUDE"):
                self.telemetry.keep(msg)
                found = True
        if found:
            self.last_state_wall = time.monotonic()
        return found

    def _take_wind(self, msg) -> None:
        """The vehicle's wind estimate from its WIND message (ignored unless finite and below 100 m/s)."""
        if math.isfinite(msg.speed) and math.isfinite(msg.direction) and 0 <= msg.speed < 100:
            w_n, w_e = wind_ne_from(float(msg.speed), float(msg.direction))
            self.autopilot_wind_ne = to_centimetres((w_n, w_e))  # the message's float32, to 1 cm/s

    def wind_ne(self, t: float, gpi, attitude) -> tuple[float, float]:
        """The wind the model flies in: the vehicle's WIND if it sends one, else the agent's own estimate."""
        if self.airspeed_m_s is not None:
            self.own_wind.update(t, (gpi.vx * 0.01, gpi.vy * 0.01), self.airspeed_m_s, float(attitude.yaw),
                                 float(attitude.roll), float(attitude.pitch), gpi.vz * 0.01)
        if self.autopilot_wind_ne is not None:
            return self.autopilot_wind_ne
        return to_centimetres(self.own_wind.estimate_ne)

    def _refused(self, ack) -> None:
        self.nacks += 1
        if self.nacks <= 5:
            self.say(f"command {ack.command} refused with result {ack.result}")

    def _done(self) -> AgentOutcome:
        skipped = f" ({self.stale_states} states skipped: a newer one was waiting)" if self.stale_states else ""
        self.say(f"mission time {self.config.duration_s:g} s reached after {self.steps} steps{skipped}")
        return AgentOutcome(0, self.steps, "done")

    def _control_step(self, t_ms: int, gpi, attitude) -> AgentOutcome | None:
        """State -> NMPC step -> prediction out -> commands out -> log; the outcome once the mission is over."""
        config = self.config
        t = (t_ms - config.mission_start_ms) * 1e-3
        if t >= config.duration_s - 1e-9:
            return self._done()
        wind = self.wind_ne(t, gpi, attitude)
        state = state_from_telemetry(config.origin, gpi, attitude, self.psi, wind)
        self.psi = state[2]
        heard = self.link.poll(t, self.ts)
        self._want_traffic(self.traffic.needed(heard, t, self.ts, self.link.table.timeout_s,
                                               lambda awaited: self._beyond_traffic_reach(awaited, t, state, wind)))
        heard = heard + self.traffic.stand_ins(heard, t, self.ts, self.nmpc.settings.horizon_steps)
        result = self.nmpc.step(t, state, heard, wind)
        self.link.publish(self.nmpc.prediction_message(t, result), self._far_neighbours(t, state, wind))
        v_cmd, roll_cmd = self._command(t_ms, result.command)
        self.steps += 1
        self.next_step_ms = t_ms + int(round(self.ts * 1000))
        key = result.priority
        self.log.row((t, t_ms, *state.tolist(), v_cmd, roll_cmd, *result.desired_ne.tolist(), result.distance_error_m,
                      int(key.not_avoiding_obstacle), key.error_cm, result.solve_time_s * 1e3, int(result.ok),
                      int(result.avoiding_obstacle), int(result.avoiding_collision), len({p.vehicle_id for p in heard}),
                      result.status, *wind))
        if result.reinitialised:
            self.say(f"t = {t:.1f} s: {result.failures_in_row} failed solves in a row (last {result.status}); "
                     "plan re-initialised")
        if t + self.ts >= config.duration_s - 1e-9:
            return self._done()
        return None

    def _far_neighbours(self, t: float, state: np.ndarray, wind) -> frozenset[int]:
        """The neighbours provably out of reach (``agent.reach``): they get this prediction on heartbeats only."""
        settings = self.nmpc.settings
        steps = self.link.heartbeat_steps + 1 + self.link.max_delay_steps + settings.priority_lag_steps
        return far_neighbours(self.link.table.newest(), state[:2], t, self.nmpc.encounter_rules,
                              self._ground_speed_bound(wind), 2 * steps * settings.sample_time_s)

    def _beyond_traffic_reach(self, awaited: dict, t: float, state: np.ndarray, wind) -> frozenset[int]:
        """The neighbours of ``awaited`` (silent, or about to time out) that stay out of reach until a stand-in asked
        for now could count (``stand_in_delay_s``); the age of what was last heard of each is added."""
        settings = self.nmpc.settings
        return far_neighbours(awaited, state[:2], t, self.nmpc.encounter_rules, self._ground_speed_bound(wind),
                              stand_in_delay_s(settings.sample_time_s, settings.priority_lag_steps))

    def _ground_speed_bound(self, wind) -> float:
        """No aircraft flies faster over the ground than the fastest airspeed plus the wind."""
        return self.nmpc.settings.limits.speed_max_m_s + math.hypot(*wind)

    def _command(self, t_ms: int, command) -> tuple[float, float]:
        """MAV_CMD_GUIDED_CHANGE_SPEED when the airspeed changed, then SET_ATTITUDE_TARGET answering ``t_ms``."""
        v_cmd, roll_cmd = (float(x) for x in command)
        with sent_together(self.conn):  # one datagram
            if self.last_speed_cmd is None or abs(v_cmd - self.last_speed_cmd) > 1e-6:
                self.conn.mav.command_int_send(*self.target, 0, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, 0, 0,
                                               mavlink.SPEED_TYPE_AIRSPEED, v_cmd, 0, 0, 0, 0, 0)
                self.last_speed_cmd = v_cmd
            q = [math.cos(roll_cmd / 2), math.sin(roll_cmd / 2), 0.0, 0.0]
            self.conn.mav.set_attitude_target_send(t_ms, *self.target, MASK_ROLL_ONLY, q, 0, 0, 0, 0)
        return v_cmd, roll_cmd


def _fly(config: AgentConfig, nmpc: FormationNmpc, link: NeighbourLink, conn, log: _Log, stream: TextIO) -> AgentOutcome:
    """Find the vehicle, ask for its state at the control rate, put it in GUIDED (arm if asked), fly the mission."""
    pilot = _Pilot(config, nmpc, link, conn, log, stream)
    heartbeat = pilot.wait_for_vehicle()
    if heartbeat is None:
        return AgentOutcome(EXIT_NO_VEHICLE, 0, "no heartbeat")
    pilot.request_state_streams()
    if not pilot.enter_guided(heartbeat):
        return AgentOutcome(EXIT_NO_VEHICLE, 0, "no GUIDED")
    pilot.arm_if_asked()
    pilot.say("in GUIDED: flying")
    return pilot.fly()
