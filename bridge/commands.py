"""COMMAND_LONG and COMMAND_INT on the simulated vehicle, answered as ArduPlane answers them.

``run_command`` takes the command id and its seven parameters (COMMAND_INT's x, y, z as
params 5 to 7, with its frame; COMMAND_LONG has no frame) and returns the COMMAND_ACK result:

- MAV_CMD_DO_SET_MODE, MAV_CMD_COMPONENT_ARM_DISARM;
- MAV_CMD_GUIDED_CHANGE_SPEED and MAV_CMD_DO_CHANGE_SPEED, in GUIDED only: speed type airspeed
  sets the airspeed, inside AIRSPEED_MIN/MAX (else FAILED); speed type ground speed sets the
  minimum ground speed, as ArduPlane's MIN_GNDSPD (in still air the airspeed flown is at least
  that, within the limits); other speed types (climb, descent) FAILED, as ArduPlane answers;
- MAV_CMD_GUIDED_CHANGE_ALTITUDE: the altitude (relative to home, or AMSL in a GLOBAL frame),
  in GUIDED only, inside the vehicle's altitude limits (else FAILED);
- MAV_CMD_SET_MESSAGE_INTERVAL (on the channel it came in on), MAV_CMD_REQUEST_MESSAGE, MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
  MAV_CMD_GET_HOME_POSITION (the requested messages go to the vehicle's outbox);
- anything else: UNSUPPORTED. NaN or infinite parameters are DENIED and counted.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

from bridge.streams import DEFAULT_RATES_HZ, STREAMABLE
from mavlink.dialect import mavlink

if TYPE_CHECKING:
    from bridge.vehicle import SimulatedPlane

__all__ = ["run_command"]


def run_command(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    """Carry out ``command`` with parameters ``p`` on ``plane`` at simulated ``now_s``; returns the MAV_RESULT."""
    plane.counters.commands += 1
    handler = _HANDLERS.get(command)
    if handler is None:
        plane.count(f"COMMAND {command}")
        return mavlink.MAV_RESULT_UNSUPPORTED
    return handler(plane, command, p, frame, now_s)


def _denied_invalid(plane: SimulatedPlane) -> int:
    plane.counters.invalid_fields += 1
    return mavlink.MAV_RESULT_DENIED


def _set_mode(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    return plane.request_mode(p[1])


def _arm_disarm(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    if p[0] not in (0.0, 1.0):
        return _denied_invalid(plane)
    if plane.armed != (p[0] == 1.0):
        plane.armed = p[0] == 1.0
        plane.statustext(mavlink.MAV_SEVERITY_INFO, "Throttle armed" if plane.armed else "Throttle disarmed")
    return mavlink.MAV_RESULT_ACCEPTED


def _change_speed(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    speed_type, speed = p[0], p[1]
    if not (math.isfinite(speed_type) and math.isfinite(speed)):
        return _denied_invalid(plane)
    if not plane.guided:
        plane.counters.ignored_not_guided += 1
        return mavlink.MAV_RESULT_FAILED
    if int(speed_type) not in (mavlink.SPEED_TYPE_AIRSPEED, mavlink.SPEED_TYPE_GROUNDSPEED):
        return mavlink.MAV_RESULT_FAILED  # climb and descent speeds: ArduPlane fails them too
    if command == mavlink.MAV_CMD_DO_CHANGE_SPEED and speed == -1:
        return mavlink.MAV_RESULT_ACCEPTED  # -1: no change
    if int(speed_type) == mavlink.SPEED_TYPE_GROUNDSPEED:
        if speed < 0:
            return _denied_invalid(plane)
        plane.min_ground_speed_m_s = float(speed)
        return mavlink.MAV_RESULT_ACCEPTED
    if speed <= 0:
        return _denied_invalid(plane)
    if not plane.param("AIRSPEED_MIN") <= speed <= plane.param("AIRSPEED_MAX"):
        return mavlink.MAV_RESULT_FAILED
    plane.target_airspeed_m_s = float(speed)
    return mavlink.MAV_RESULT_ACCEPTED


def _change_altitude(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    altitude = p[6]
    if not math.isfinite(altitude):
        return _denied_invalid(plane)
    if not plane.guided:
        plane.counters.ignored_not_guided += 1
        return mavlink.MAV_RESULT_FAILED
    if frame in (None, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        altitude_amsl = plane.origin.altitude_m + altitude
    elif frame in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
        altitude_amsl = altitude
    else:
        return mavlink.MAV_RESULT_DENIED
    if not plane.limits.altitude_min_m <= altitude_amsl <= plane.limits.altitude_max_m:
        return mavlink.MAV_RESULT_FAILED
    plane.target_altitude_m = float(altitude_amsl)
    return mavlink.MAV_RESULT_ACCEPTED


def _set_message_interval(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    if not (math.isfinite(p[0]) and math.isfinite(p[1])):
        return _denied_invalid(plane)
    mid, interval_us = int(p[0]), p[1]
    if mid not in STREAMABLE:
        return mavlink.MAV_RESULT_UNSUPPORTED
    if interval_us == -1:
        plane.command_streams.set_interval(mid, None, now_s)
    elif interval_us == 0:
        plane.command_streams.set_interval(mid, 1.0 / DEFAULT_RATES_HZ[mid] if mid in DEFAULT_RATES_HZ else None, now_s)
    elif interval_us > 0:
        plane.command_streams.set_interval(mid, interval_us * 1e-6, now_s)
    else:
        return _denied_invalid(plane)
    return mavlink.MAV_RESULT_ACCEPTED


def _request_message(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    if not math.isfinite(p[0]):
        return _denied_invalid(plane)
    msg = plane.message(int(p[0]), now_s)
    if msg is None:
        return mavlink.MAV_RESULT_UNSUPPORTED
    plane.queue(msg)
    return mavlink.MAV_RESULT_ACCEPTED


def _send_one(msg_id: int) -> Callable[..., int]:
    """A handler that queues message ``msg_id`` (its content does not depend on the time) and accepts."""
    def handler(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
        plane.queue(plane.message(msg_id, 0.0))
        return mavlink.MAV_RESULT_ACCEPTED
    return handler


def _mission_start(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    """MAV_CMD_MISSION_START: fly the mission in AUTO from item ``p[0]`` (0: the first after home)."""
    first = p[0] if math.isfinite(p[0]) else -1
    if len(plane.mission.items) < 2 or not 0 <= first < len(plane.mission.items) or first != int(first):
        return _denied_invalid(plane)
    plane.navigator.start(plane.mission.items, int(first))
    return plane.request_mode(mavlink.PLANE_MODE_AUTO)


def _set_mission_current(plane: SimulatedPlane, command: int, p: tuple, frame: int | None, now_s: float) -> int:
    """MAV_CMD_DO_SET_MISSION_CURRENT: the item to fly next."""
    seq = p[0] if math.isfinite(p[0]) else -1
    if not 0 <= seq < len(plane.mission.items) or seq != int(seq):
        return _denied_invalid(plane)
    plane.navigator.start(plane.mission.items, int(seq))
    plane.queue(plane.mission_current_message())
    return mavlink.MAV_RESULT_ACCEPTED


_HANDLERS: dict[int, Callable[[SimulatedPlane, int, tuple, int | None, float], int]] = {
    mavlink.MAV_CMD_DO_SET_MODE: _set_mode,
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
    mavlink.MAV_CMD_GUIDED_CHANGE_SPEED: _change_speed,
    mavlink.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
    mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE: _change_altitude,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
    mavlink.MAV_CMD_REQUEST_MESSAGE: _request_message,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _send_one(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
    mavlink.MAV_CMD_GET_HOME_POSITION: _send_one(mavlink.MAVLINK_MSG_ID_HOME_POSITION),
    mavlink.MAV_CMD_MISSION_START: _mission_start,
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
}
