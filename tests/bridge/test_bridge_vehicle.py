"""The ArduPlane-like vehicle without sockets: messages in, replies and flight commands out."""

import math

import numpy as np
import pytest

from bridge.parameters import Tunable
from bridge.streams import TCP_CHANNEL, UDP_CHANNEL
from bridge.vehicle import MODES, SimulatedPlane, VehicleLimits
from mavlink.attitude import euler_to_quaternion, quaternion_to_euler
from mavlink.dialect import mavlink, new_codec
from mission.geodetic import GeodeticOrigin
from sim.snapshot import AircraftSnapshot

ORIGIN = GeodeticOrigin(-35.363261, 149.165230, 584.0)
LIMITS = VehicleLimits(95.0, 205.0, 35.0, 300.0, 6000.0)
GCS = new_codec(255, 190)


def _snapshot(**kw) -> AircraftSnapshot:
    base = dict(north_m=100.0, east_m=-50.0, altitude_m=3000.0, roll_rad=0.0, pitch_rad=0.02, yaw_rad=math.radians(90),
                roll_rate_rad_s=0.0, pitch_rate_rad_s=0.0, yaw_rate_rad_s=0.0, airspeed_m_s=150.0,
                velocity_north_m_s=0.0, velocity_east_m_s=150.0, velocity_down_m_s=0.0, throttle=0.5)
    base.update(kw)
    return AircraftSnapshot(**base)


def _plane(**kw) -> SimulatedPlane:
    return SimulatedPlane(1, new_codec(1, 1), ORIGIN, LIMITS, _snapshot(), airspeed_range_m_s=(100.0, 200.0), **kw)


def _wire(msg):
    """Through the wire and back, as the endpoint would see it."""
    return new_codec(1, 1).parse_buffer(msg.pack(GCS))[0]


def _command(plane, command, *params, now=0.0, use_int=False, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    p = list(params) + [0.0] * (7 - len(params))
    if use_int:
        msg = GCS.command_int_encode(1, 1, frame, command, 0, 0, p[0], p[1], p[2], p[3], int(p[4]), int(p[5]), p[6])
    else:
        msg = GCS.command_long_encode(1, 1, command, 0, *p)
    replies = plane.handle(_wire(msg), now)
    acks = [r for r in replies if r.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and acks[0].command == command
    return acks[0].result


def _guided(plane):
    assert _command(plane, mavlink.MAV_CMD_DO_SET_MODE, 1, MODES["GUIDED"]) == mavlink.MAV_RESULT_ACCEPTED


def _roll(plane, roll_rad, ms=0, now=0.0, q=None):
    msg = GCS.set_attitude_target_encode(ms, 1, 1, 0b01000111, q or euler_to_quaternion(roll_rad, 0.0, 0.0), 0, 0, 0, 0)
    return plane.handle(_wire(msg), now)


def test_heartbeat_says_fixed_wing_ardupilot_with_mode_and_armed_state():
    plane = _plane()
    hb = plane.heartbeat()
    assert (hb.type, hb.autopilot, hb.custom_mode) == (mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0)
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    _guided(plane)
    assert _command(plane, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    hb = plane.heartbeat()
    assert hb.custom_mode == 15 and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED and hb.system_status == mavlink.MAV_STATE_ACTIVE


def test_set_mode_message_is_acknowledged_and_unsimulated_modes_are_unsupported():
    plane = _plane()
    ack = plane.handle(_wire(GCS.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)), 0.0)[0]
    assert (ack.command, ack.result) == (mavlink.MAVLINK_MSG_ID_SET_MODE, mavlink.MAV_RESULT_ACCEPTED)
    assert plane.mode == MODES["FBWA"]
    assert _command(plane, mavlink.MAV_CMD_DO_SET_MODE, 1, 1) == mavlink.MAV_RESULT_UNSUPPORTED  # CIRCLE
    assert _command(plane, mavlink.MAV_CMD_DO_SET_MODE, 1, float("nan")) == mavlink.MAV_RESULT_DENIED
    assert plane.mode == MODES["FBWA"]


def test_unknown_command_gets_unsupported():
    assert _command(_plane(), mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 100) == mavlink.MAV_RESULT_UNSUPPORTED


def test_roll_target_is_taken_in_guided_only_and_clamped_to_the_roll_limit():
    plane = _plane()
    _roll(plane, math.radians(20))
    assert plane.counters.ignored_not_guided == 1
    _guided(plane)
    _roll(plane, math.radians(20), ms=500)
    airspeed, roll, altitude = plane.flight_command(0.1, _snapshot())
    assert roll == pytest.approx(math.radians(20), abs=1e-6) and plane.answered_ms == 500
    _roll(plane, math.radians(90), ms=1000)  # a 90 deg roll: flown at the roll limit
    assert plane.flight_command(0.2, _snapshot())[1] == pytest.approx(math.radians(35.0))
    assert airspeed == 150.0 and altitude == 3000.0


def test_invalid_quaternions_are_counted_and_ignored():
    plane = _plane()
    _guided(plane)
    _roll(plane, math.radians(10), ms=0)
    for q in ([float("nan"), 0, 0, 0], [float("inf"), 0, 0, 0], [3.0, 0.0, 0.0, 0.0]):
        _roll(plane, 0.0, q=q)
    assert plane.counters.invalid_fields == 3
    assert plane.flight_command(0.1, _snapshot())[1] == pytest.approx(math.radians(10), abs=1e-6)


def test_airspeed_commands_follow_arduplane():
    plane = _plane()
    airspeed = mavlink.SPEED_TYPE_AIRSPEED
    assert _command(plane, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, airspeed, 160, use_int=True) == mavlink.MAV_RESULT_FAILED
    _guided(plane)
    assert _command(plane, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, airspeed, 160, use_int=True) == mavlink.MAV_RESULT_ACCEPTED
    assert plane.target_airspeed_m_s == 160
    assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, airspeed, 170) == mavlink.MAV_RESULT_ACCEPTED
    assert plane.target_airspeed_m_s == 170
    assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, airspeed, -1) == mavlink.MAV_RESULT_ACCEPTED  # no change
    assert _command(plane, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, airspeed, 250) == mavlink.MAV_RESULT_FAILED
    assert _command(plane, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, airspeed, -20) == mavlink.MAV_RESULT_DENIED
    assert _command(plane, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, airspeed, float("nan")) == mavlink.MAV_RESULT_DENIED
    assert _command(plane, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, airspeed, float("inf")) == mavlink.MAV_RESULT_DENIED
    assert plane.target_airspeed_m_s == 170 and plane.flight_command(0.0, _snapshot())[0] == 170


def test_speed_types_follow_arduplane():
    """Ground speed (MAVSDK's set_current_speed) sets a floor, as MIN_GNDSPD; climb and descent speeds fail."""
    plane = _plane()
    _guided(plane)
    ground = mavlink.SPEED_TYPE_GROUNDSPEED
    assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.SPEED_TYPE_AIRSPEED, 150) == mavlink.MAV_RESULT_ACCEPTED
    assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, ground, 180) == mavlink.MAV_RESULT_ACCEPTED
    assert plane.min_ground_speed_m_s == 180 and plane.flight_command(0.0, _snapshot())[0] == 180  # still air
    assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, ground, 120) == mavlink.MAV_RESULT_ACCEPTED
    assert plane.flight_command(0.0, _snapshot())[0] == 150  # a floor below the airspeed changes nothing
    assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, ground, -3) == mavlink.MAV_RESULT_DENIED
    for climb_or_descent in (mavlink.SPEED_TYPE_CLIMB_SPEED, mavlink.SPEED_TYPE_DESCENT_SPEED):
        assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, climb_or_descent, 5) == mavlink.MAV_RESULT_FAILED


def test_altitude_command_frames_and_limits():
    plane = _plane()
    _guided(plane)
    cmd = mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE
    assert _command(plane, cmd, 0, 0, 0, 0, 0, 0, 2500.0, use_int=True) == mavlink.MAV_RESULT_ACCEPTED
    assert plane.target_altitude_m == pytest.approx(584.0 + 2500.0)  # relative to home
    assert _command(plane, cmd, 0, 0, 0, 0, 0, 0, 3500.0, use_int=True, frame=mavlink.MAV_FRAME_GLOBAL_INT) \
        == mavlink.MAV_RESULT_ACCEPTED
    assert plane.target_altitude_m == 3500.0
    assert _command(plane, cmd, 0, 0, 0, 0, 0, 0, 50000.0, use_int=True) == mavlink.MAV_RESULT_FAILED
    assert _command(plane, cmd, 0, 0, 0, 0, 0, 0, float("nan"), use_int=True) == mavlink.MAV_RESULT_DENIED
    assert plane.target_altitude_m == 3500.0


def test_guided_override_times_out_into_a_loiter_and_says_so():
    plane = _plane()
    _guided(plane)
    _roll(plane, math.radians(25), ms=0, now=0.0)
    assert plane.flight_command(2.9, _snapshot())[1] == pytest.approx(math.radians(25), abs=1e-6)
    snap = _snapshot(yaw_rad=math.radians(120), roll_rad=math.radians(25))
    _, roll, _ = plane.flight_command(3.1, snap)
    texts = [m.text for m in plane.take_outbox() if m.get_type() == "STATUSTEXT"]
    assert any("Guided timeout: loiter" in t for t in texts) and plane.counters.guided_timeouts == 1
    assert plane.loiter_center_ne == (snap.north_m, snap.east_m)  # about where the timeout found it, as ArduPlane
    assert abs(roll) <= plane.roll_limit_rad  # the loiter law flies it (its circle is tested below)
    _roll(plane, math.radians(-5), ms=3500, now=3.5)  # a new target ends the hold
    assert plane.flight_command(3.6, snap)[1] == pytest.approx(math.radians(-5), abs=1e-6)


def test_guided_timeout_is_a_real_parameter():
    plane = _plane()
    _guided(plane)
    reply = plane.handle(_wire(GCS.param_set_encode(1, 1, b"GUID_TIMEOUT", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)), 0.0)
    assert reply[0].get_type() == "PARAM_VALUE" and reply[0].param_value == 1.0
    _roll(plane, math.radians(10), now=0.0)
    plane.flight_command(1.1, _snapshot())
    assert plane.counters.guided_timeouts == 1


def test_parameter_protocol_lists_reads_sets_and_refuses():
    written = {}
    gain = Tunable("FML_ROLL_P", lambda: written.get("v", 2.0), lambda v: written.__setitem__("v", v), 0.0, 100.0)
    plane = _plane(tunables=(gain,))
    values = plane.handle(_wire(GCS.param_request_list_encode(1, 1)), 0.0)
    names = [v.param_id for v in values]
    assert {"GUID_TIMEOUT", "AIRSPEED_MIN", "AIRSPEED_MAX", "ROLL_LIMIT_DEG", "FML_ROLL_P"} <= set(names)
    assert all(v.param_count == len(values) for v in values) and sorted(v.param_index for v in values) == list(range(len(values)))
    plane.handle(_wire(GCS.param_set_encode(1, 1, b"FML_ROLL_P", 3.5, mavlink.MAV_PARAM_TYPE_REAL32)), 0.0)
    assert written["v"] == 3.5  # reached the plant
    read = plane.handle(_wire(GCS.param_request_read_encode(1, 1, b"FML_ROLL_P", -1)), 0.0)[0]
    assert read.param_value == 3.5
    reply = plane.handle(_wire(GCS.param_set_encode(1, 1, b"ROLL_LIMIT_DEG", 80.0, mavlink.MAV_PARAM_TYPE_REAL32)), 0.0)
    assert reply[0].param_value == 35.0 and plane.counters.bad_param_sets == 1  # above the airframe's limit
    plane.handle(_wire(GCS.param_set_encode(1, 1, b"AIRSPEED_MAX", 150.0, mavlink.MAV_PARAM_TYPE_REAL32)), 0.0)
    _guided(plane)
    assert _command(plane, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, 0, 170) == mavlink.MAV_RESULT_FAILED


def test_messages_for_another_system_are_counted_and_ignored():
    plane = _plane()
    msg = GCS.command_long_encode(7, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0, 0, 0)
    assert plane.handle(_wire(msg), 0.0) == [] and plane.mode == 0 and plane.counters.other_system == 1


def test_each_channel_streams_at_its_own_rates():
    """SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM change the channel they came in on, as ArduPilot's channels do."""
    plane = _plane()
    stop_gps = GCS.command_long_encode(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
                                       -1, 0, 0, 0, 0, 0)
    assert plane.handle(_wire(stop_gps), 0.0, UDP_CHANNEL)[0].result == mavlink.MAV_RESULT_ACCEPTED
    plane.handle(_wire(GCS.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_EXTRA1, 10, 1)), 0.0, TCP_CHANNEL)
    sent = plane.telemetry_by_channel(0.0, _snapshot(), (), (UDP_CHANNEL, TCP_CHANNEL))
    to = {m.get_type(): channels for m, channels in sent}
    assert to["GPS_RAW_INT"] == {TCP_CHANNEL} and to["GLOBAL_POSITION_INT"] == {UDP_CHANNEL, TCP_CHANNEL}
    attitude_at = [k * 0.05 for k in range(1, 21) for m, channels in plane.telemetry_by_channel(
        k * 0.05, _snapshot(), (), (UDP_CHANNEL, TCP_CHANNEL)) if m.get_type() == "ATTITUDE" and channels == {TCP_CHANNEL}]
    assert attitude_at == pytest.approx([0.1 * k for k in range(1, 11) if k % 5])  # 10 Hz on TCP; UDP's 4 Hz with it
    assert mavlink.MAVLINK_MSG_ID_GPS_RAW_INT not in [m.get_msgId() for m in plane.telemetry(5.0, _snapshot())]


def test_message_intervals_and_one_off_requests():
    plane = _plane()

    def ids(msgs):
        return [m.get_msgId() for m in msgs]

    first = plane.telemetry(0.0, _snapshot())
    assert mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT in ids(first) and mavlink.MAVLINK_MSG_ID_HEARTBEAT in ids(first)
    assert _command(plane, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 100000) \
        == mavlink.MAV_RESULT_ACCEPTED
    assert _command(plane, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, -1) \
        == mavlink.MAV_RESULT_ACCEPTED
    times = [k * 0.05 for k in range(1, 21) if mavlink.MAVLINK_MSG_ID_ATTITUDE in ids(plane.telemetry(k * 0.05, _snapshot()))]
    assert times[0] == 0.05  # at once after the change, then 10 Hz on the 0.1 s grid
    assert times[1:] == pytest.approx([0.1 * k for k in range(1, 11)])
    assert all(mavlink.MAVLINK_MSG_ID_VFR_HUD not in ids(plane.telemetry(k * 0.05, _snapshot())) for k in range(21, 60))
    replies = plane.handle(_wire(GCS.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                         mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)), 1.0)
    home = [r for r in replies if r.get_type() == "HOME_POSITION"][0]
    assert home.latitude == round(ORIGIN.latitude_deg * 1e7) and home.altitude == 584000
    replies = plane.handle(_wire(GCS.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                         mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)), 1.0)
    assert any(r.get_type() == "AUTOPILOT_VERSION" for r in replies)


def test_telemetry_fields_are_in_wire_units_and_the_common_frame():
    plane = _plane()
    msgs = {m.get_type(): m for m in plane.telemetry(12.34, _snapshot())}
    gpi, lpn, att, hud = msgs["GLOBAL_POSITION_INT"], msgs["LOCAL_POSITION_NED"], msgs["ATTITUDE"], msgs["VFR_HUD"]
    assert gpi.time_boot_ms == 12340 and gpi.alt == 3_000_000 and gpi.relative_alt == 2_416_000
    assert gpi.vy == 15000 and gpi.vx == 0 and gpi.hdg == 9000
    assert (lpn.x, lpn.y, lpn.z) == pytest.approx((100.0, -50.0, 584.0 - 3000.0))
    assert att.yaw == pytest.approx(math.pi / 2) and att.pitch == pytest.approx(0.02)
    assert hud.airspeed == pytest.approx(150.0) and hud.heading == 90 and hud.throttle == 50
    assert msgs["SYSTEM_TIME"].time_boot_ms == 12340


def test_quaternion_round_trip():
    for roll, pitch, yaw in ((0.3, -0.1, 2.0), (-1.2, 0.4, -3.0), (0.0, 0.0, 0.0)):
        assert quaternion_to_euler(euler_to_quaternion(roll, pitch, yaw)) == pytest.approx((roll, pitch, yaw))


def test_gps_raw_int_extended_sys_state_and_home_stream_from_the_start():
    """What ground stations ask for (issue 13): a 3D fix at the true position, in-air fixed-wing state, home."""
    from bridge.streams import DEFAULT_RATES_HZ
    from bridge.telemetry import encode_telemetry
    from mission.geodetic import geodetic_from_ned

    for msg_id in (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                   mavlink.MAVLINK_MSG_ID_HOME_POSITION):
        assert DEFAULT_RATES_HZ[msg_id] > 0
    codec = new_codec(1, 1)
    snap = _snapshot()
    gps = encode_telemetry(codec, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, snap, ORIGIN, 12.5, 1)
    lat, lon, _ = geodetic_from_ned(ORIGIN, snap.north_m, snap.east_m)
    assert gps.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX and gps.time_usec == 12_500_000
    assert gps.lat == round(float(lat) * 1e7) and gps.lon == round(float(lon) * 1e7) and gps.alt == 3_000_000
    assert gps.vel == 15000 and gps.cog == 9000  # 150 m/s east
    state = encode_telemetry(codec, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, snap, ORIGIN, 12.5, 1)
    assert state.vtol_state == mavlink.MAV_VTOL_STATE_FW and state.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    assert _wire(gps).get_type() == "GPS_RAW_INT"


def test_mavlink_ftp_is_answered_with_a_nak():
    """Issue 13: an FTP request unanswered made ground stations wait for their timeouts before the parameter fallback."""
    from bridge.ftp import FTP_ERR_FILE_NOT_FOUND, FTP_ERR_UNKNOWN_COMMAND, FTP_NAK

    plane = _plane()
    gcs = new_codec(255, 190)
    for opcode, error in ((4, FTP_ERR_FILE_NOT_FOUND), (3, FTP_ERR_FILE_NOT_FOUND), (1, FTP_ERR_UNKNOWN_COMMAND)):
        path = b"@PARAM/param.pck"
        payload = [7, 0, 0, opcode, len(path), 0, 0, 0, 0, 0, 0, 0] + list(path)
        request = gcs.file_transfer_protocol_encode(0, 1, 1, payload + [0] * (251 - len(payload)))
        replies = plane.handle(_wire(request), 0.0)
        assert len(replies) == 1
        nak = list(replies[0].payload)
        assert (nak[0], nak[3], nak[5], nak[12]) == (8, FTP_NAK, opcode, error)  # seq + 1, NAK of the opcode, why
        assert replies[0].target_system == 255 and replies[0].target_component == 190


@pytest.mark.parametrize("mode, centre", [("LOITER", None), ("RTL", (0.0, 0.0))])
def test_loiter_and_rtl_circle_their_point_at_a_radius_the_aircraft_can_fly(mode, centre):
    from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams

    start = np.array([3000.0, -2000.0, 0.0, 150.0, 0.0])
    aircraft = KinematicAircraft(start, KinematicPlantParams(), 3000.0)
    plane = SimulatedPlane(1, new_codec(1, 1), ORIGIN, LIMITS, aircraft.snapshot(), airspeed_range_m_s=(100.0, 200.0))
    assert _command(plane, mavlink.MAV_CMD_DO_SET_MODE, 1, MODES[mode]) == mavlink.MAV_RESULT_ACCEPTED
    centre = centre or (3000.0, -2000.0)
    assert plane.loiter_center_ne == centre
    radius = plane.loiter_radius_m(150.0)
    assert radius == pytest.approx(150.0**2 / (9.80665 * math.tan(0.8 * plane.roll_limit_rad)))  # wider than 60 m
    distances = []
    for k in range(6000):  # 600 s
        airspeed, roll, _ = plane.flight_command(0.1 * k, aircraft.snapshot())
        assert abs(roll) <= plane.roll_limit_rad + 1e-9
        aircraft.advance(np.array([airspeed, roll]), 0.1)
        distances.append(math.hypot(aircraft.state[0] - centre[0], aircraft.state[1] - centre[1]))
    settled = np.array(distances[-1500:])  # the last 150 s
    assert np.all(np.abs(settled - radius) < 0.05 * radius)


def test_the_mission_protocol_lists_home_stores_an_upload_and_clears_it():
    """Issue 13: MISSION_REQUEST_LIST went unanswered (ArduPlane always answers; MAVProxy's wp list asks it)."""
    plane = _plane()
    gcs = new_codec(255, 190)

    def send(msg):
        return plane.handle(_wire(msg), 0.0)

    count = send(gcs.mission_request_list_encode(1, 1))[0]
    assert count.get_type() == "MISSION_COUNT" and count.count == 1 and count.target_system == 255
    home = send(gcs.mission_request_int_encode(1, 1, 0))[0]
    assert home.get_type() == "MISSION_ITEM_INT" and home.seq == 0 and home.current == 1
    assert (home.x, home.y) == (round(ORIGIN.latitude_deg * 1e7), round(ORIGIN.longitude_deg * 1e7))
    # upload home + 2 waypoints, answering each request
    request = send(gcs.mission_count_encode(1, 1, 3))[0]
    points = [(0, 0), (-353600000, 1491600000), (-353500000, 1491500000)]
    for _ in range(3):
        assert request.get_type() == "MISSION_REQUEST_INT"
        lat, lon = points[request.seq]
        request = send(gcs.mission_item_int_encode(1, 1, request.seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                   mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, lat, lon, 500.0))[0]
    assert request.get_type() == "MISSION_ACK" and request.type == mavlink.MAV_MISSION_ACCEPTED
    assert send(gcs.mission_request_list_encode(1, 1))[0].count == 3
    second = send(gcs.mission_request_int_encode(1, 1, 2))[0]
    assert (second.x, second.y, second.z) == (-353500000, 1491500000, 500.0)
    assert send(gcs.mission_request_int_encode(1, 1, 9))[0].type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    # geofence and rally points hold nothing
    fence = mavlink.MAV_MISSION_TYPE_FENCE
    assert send(gcs.mission_request_list_encode(1, 1, fence))[0].count == 0
    assert send(gcs.mission_count_encode(1, 1, 2, fence))[0].type == mavlink.MAV_MISSION_UNSUPPORTED
    assert send(gcs.mission_clear_all_encode(1, 1))[0].type == mavlink.MAV_MISSION_ACCEPTED
    assert send(gcs.mission_request_list_encode(1, 1))[0].count == 1  # home stays


@pytest.mark.parametrize("wind_from_deg, wind_m_s", [(0.0, 0.0), (90.0, 20.0)])
def test_minimum_ground_speed_holds_in_closed_loop_in_still_air_and_into_a_headwind(wind_from_deg, wind_m_s):
    """DO_CHANGE_SPEED ground speed 180 while flying east at 150 m/s airspeed: after 60 s the ground speed is 180,
    in still air and against a 20 m/s headwind (the airspeed then about 200)."""
    from mission.wind import Wind
    from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams

    aircraft = KinematicAircraft(np.array([0.0, 0.0, math.pi / 2, 150.0, 0.0]), KinematicPlantParams(), 3000.0,
                                 Wind(wind_m_s, wind_from_deg))
    plane = SimulatedPlane(1, new_codec(1, 1), ORIGIN, VehicleLimits(95.0, 250.0, 35.0, 300.0, 6000.0),
                           aircraft.snapshot(), airspeed_range_m_s=(100.0, 240.0))
    _guided(plane)
    assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.SPEED_TYPE_AIRSPEED, 150) == mavlink.MAV_RESULT_ACCEPTED
    assert _command(plane, mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.SPEED_TYPE_GROUNDSPEED, 180) == \
        mavlink.MAV_RESULT_ACCEPTED
    for k in range(1200):
        airspeed, roll, altitude = plane.flight_command(k * 0.05, aircraft.snapshot())
        aircraft.advance(np.array([airspeed, 0.0]), 0.05)
    snap = aircraft.snapshot()
    assert math.hypot(snap.velocity_north_m_s, snap.velocity_east_m_s) == pytest.approx(180.0, abs=1.0)


def test_a_sensor_parameter_the_sensors_refuse_is_answered_with_the_value_in_force():
    plane = _plane()
    reply = plane.handle(_wire(GCS.param_set_encode(1, 1, b"SIM_GPS_HZ", 0.05, mavlink.MAV_PARAM_TYPE_REAL32)), 0.0)
    assert reply[0].get_type() == "PARAM_VALUE" and reply[0].param_value == 0.0  # 0.05 Hz: neither ideal nor >= 0.1
    assert plane.counters.bad_param_sets == 1 and plane.sensors.params.gps_rate_hz == 0.0
    plane.handle(_wire(GCS.param_set_encode(1, 1, b"SIM_GPS_HZ", 5.0, mavlink.MAV_PARAM_TYPE_REAL32)), 0.0)
    assert plane.sensors.params.gps_rate_hz == 5.0
