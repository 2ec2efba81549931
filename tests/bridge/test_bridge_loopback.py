"""The MAVLink endpoints over loopback, with pymavlink as the client and JSBSim behind them."""

import math
import random
import socket

import pytest

from mavlink.attitude import euler_to_quaternion
from mavlink.dialect import mavlink, new_codec
from mavlink.modes import GUIDED
from mavlink.signing import enable_signing
from tests.bridge.bridge_harness import client, served, wait_for
from tests.waiting import wait_until

pytestmark = pytest.mark.mavlink  # every test serves the world on loopback UDP

MASK_ROLL_ONLY = 0b01000111  # ignore body rates and throttle: attitude (roll) only


def _guided(conn) -> None:
    conn.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
    ack = wait_for(conn, lambda m: m.command == mavlink.MAVLINK_MSG_ID_SET_MODE, types="COMMAND_ACK")
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED


def _fly_roll(conn, roll_rad: float, until_ms: int, on_state=None) -> None:
    """Answer every control boundary (ATTITUDE at a multiple of 500 ms) with a roll target, until ``until_ms``."""
    answered = -1
    while answered < until_ms:
        msg = conn.recv_match(type="ATTITUDE", blocking=True, timeout=5)
        assert msg is not None, "telemetry stopped"
        if on_state is not None:
            on_state(msg)
        if msg.time_boot_ms % 500 == 0 and msg.time_boot_ms > answered:
            answered = msg.time_boot_ms
            conn.mav.set_attitude_target_send(msg.time_boot_ms, 1, 1, MASK_ROLL_ONLY,
                                              euler_to_quaternion(roll_rad, 0, 0), 0, 0, 0, 0)


@pytest.mark.jsbsim
@pytest.mark.slow
def test_roll_command_banks_the_jet_within_the_inner_loop_response(tmp_path):
    with served(tmp_path) as (world, base):
        conn = client(base)
        _guided(conn)
        rolls = {}
        _fly_roll(conn, math.radians(20), 6000, on_state=lambda m: rolls.__setitem__(m.time_boot_ms, m.roll))
        assert math.degrees(rolls[1000]) >= 0.632 * 20  # faster than a first-order lag of 1 s
        assert math.degrees(rolls[6000]) == pytest.approx(20, abs=1.5)
        assert world.stats.missed_deadlines[0] == 0


@pytest.mark.jsbsim
@pytest.mark.slow  # 20 s of JSBSim flight in lockstep
def test_airspeed_command_changes_airspeed(tmp_path):
    with served(tmp_path) as (world, base):
        conn = client(base)
        _guided(conn)
        conn.mav.command_int_send(1, 1, 0, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, 0, 0,
                                  mavlink.SPEED_TYPE_AIRSPEED, 165.0, 0, 0, 0, 0, 0)
        ack = wait_for(conn, lambda m: m.command == mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, types="COMMAND_ACK")
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        _fly_roll(conn, 0.0, 20000)
        hud = wait_for(conn, lambda m: True, types="VFR_HUD")
        assert hud.airspeed == pytest.approx(165.0, abs=1.5)


@pytest.mark.jsbsim
@pytest.mark.slow
def test_silent_client_triggers_the_guided_timeout(tmp_path):
    with served(tmp_path, deadline_s=0.05) as (world, base):
        conn = client(base)
        _guided(conn)
        _fly_roll(conn, math.radians(15), 0)  # one answer, then silence
        text = wait_for(conn, lambda m: "Guided timeout" in m.text, timeout_s=15, types="STATUSTEXT")
        assert text is not None and text.severity == mavlink.MAV_SEVERITY_WARNING
        assert world.endpoints[0].plane.counters.guided_timeouts == 1
        assert world.stats.missed_deadlines[0] >= 5  # every step it did not answer is counted


def test_unknown_command_is_unsupported_and_parameters_answer(tmp_path):
    with served(tmp_path, plant="kinematic") as (world, base):
        conn = client(base)
        conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
        ack = wait_for(conn, lambda m: m.command == mavlink.MAV_CMD_NAV_LAND, types="COMMAND_ACK")
        assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED
        conn.mav.param_request_read_send(1, 1, b"GUID_TIMEOUT", -1)
        value = wait_for(conn, lambda m: m.param_id == "GUID_TIMEOUT", types="PARAM_VALUE")
        assert value.param_value == 3.0
        conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                   0, 0, 0, 0, 0, 0)
        assert wait_for(conn, lambda m: True, types="AUTOPILOT_VERSION") is not None


def test_garbage_never_crashes_the_bridge_and_is_counted(tmp_path):
    with served(tmp_path, plant="kinematic") as (world, base):
        conn = client(base)
        endpoint = world.endpoints[0]
        target = ("127.0.0.1", endpoint.local_port)
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rng = random.Random(7)
        gcs = new_codec(255, 190)
        good = gcs.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, GUIDED, 0, 0, 0, 0, 0).pack(gcs)
        corrupted = bytearray(good)
        corrupted[-1] ^= 0xFF  # bad CRC
        for payload in [bytes(rng.randrange(256) for _ in range(200)) for _ in range(20)] + [good[:7], bytes(corrupted)]:
            raw.sendto(payload, target)
        raw.sendto(gcs.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, GUIDED, 0, 0, 0, 0, 0).pack(gcs), target)
        ack = wait_for(conn, lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE, types="COMMAND_ACK")
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED  # still answering
        # a NaN, an infinite and a negative airspeed: NACKed, counted, never flown (the 90 deg roll is in
        # tests/test_bridge_vehicle.py)
        for speed in (float("nan"), float("inf"), -40.0):
            raw.sendto(gcs.command_long_encode(1, 1, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, 0, 0, speed, 0, 0, 0, 0, 0)
                       .pack(gcs), target)
            ack = wait_for(conn, lambda m: m.command == mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, types="COMMAND_ACK")
            assert ack.result == mavlink.MAV_RESULT_DENIED
        wait_until(lambda: endpoint.counters.bad_data >= 1 and endpoint.plane.counters.invalid_fields >= 3, 5.0,
                   what="the garbage counted as bad data and the 3 speeds as invalid fields")
        plane = endpoint.plane
        assert plane.param("AIRSPEED_MIN") <= plane.target_airspeed_m_s <= plane.param("AIRSPEED_MAX")
        raw.close()


def test_signed_endpoint_refuses_unsigned_wrong_and_replayed_frames(tmp_path):
    key = bytes(range(32))
    with served(tmp_path, plant="kinematic", signing_key=key) as (world, base):
        conn = client(base)  # noqa: F841  (held open: heartbeats are readable without the key)
        endpoint = world.endpoints[0]
        target = ("127.0.0.1", endpoint.local_port)
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

        def set_mode(codec):
            return codec.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, GUIDED, 0, 0, 0, 0, 0).pack(codec)

        raw.sendto(set_mode(new_codec(255, 190)), target)  # unsigned
        wrong = new_codec(255, 190)
        enable_signing(wrong, bytes(32))
        raw.sendto(set_mode(wrong), target)  # signed with another key
        refused = endpoint.counters.refused
        wait_until(lambda: refused["unsigned"] + refused["bad_signature"] >= 2, 5.0, what="both frames refused")
        assert endpoint.plane.mode == 0
        assert refused["unsigned"] == 1 and refused["bad_signature"] == 1
        right = new_codec(255, 190)
        enable_signing(right, key)
        frame = set_mode(right)
        raw.sendto(frame, target)
        wait_until(lambda: endpoint.plane.mode == GUIDED, 5.0, what="the signed SET_MODE to take the vehicle to GUIDED")
        raw.sendto(frame, target)  # the same signed frame again
        wait_until(lambda: refused["replay"] >= 1, 5.0, what="the replayed frame refused")
        assert refused == {"unsigned": 1, "bad_signature": 1, "replay": 1}
        # what the endpoint sends is signed (sampled with the world stopped: no race on its codec)
        world.stop_serving()
        wait_until(lambda: not world.serving_thread.is_alive(), 10.0, what="the world to stop serving")
        frames = _frames_sent(endpoint)
        assert frames and all(f[0] == 0xFD and f[2] & mavlink.MAVLINK_IFLAG_SIGNED for f in frames)
        raw.close()


def _frames_sent(endpoint):
    """Frames as the endpoint packs them (its codec, its signing state)."""
    sample = endpoint.plane.telemetry(0.0, endpoint.plane.last_snapshot, force=(mavlink.MAVLINK_MSG_ID_ATTITUDE,))
    return [msg.pack(endpoint.codec) for msg in sample]


def _scripted_flight(tmp_path, run: int) -> list[tuple[int, bytes]]:
    """A fixed command sequence in lockstep; returns (message id, payload) of every timed telemetry message."""
    timed = {"GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "VFR_HUD", "SYSTEM_TIME", "SYS_STATUS"}
    seen = []
    with served(tmp_path / f"run{run}", plant="jsbsim") as (world, base):
        conn = client(base)
        _guided(conn)
        answered = -1
        while answered < 10000:
            msg = conn.recv_match(blocking=True, timeout=5)
            assert msg is not None
            if msg.get_type() in timed:
                seen.append((msg.get_msgId(), bytes(msg.get_payload())))
            if msg.get_type() == "ATTITUDE" and msg.time_boot_ms % 500 == 0 and msg.time_boot_ms > answered:
                answered = msg.time_boot_ms
                roll = math.radians(25 if (answered // 2000) % 2 else -10)
                if answered == 3000:
                    conn.mav.command_int_send(1, 1, 0, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, 0, 0,
                                              mavlink.SPEED_TYPE_AIRSPEED, 170.0, 0, 0, 0, 0, 0)
                conn.mav.set_attitude_target_send(answered, 1, 1, MASK_ROLL_ONLY, euler_to_quaternion(roll, 0, 0),
                                                  0, 0, 0, 0)
    return seen


@pytest.mark.jsbsim
@pytest.mark.slow
def test_lockstep_is_deterministic_bit_for_bit(tmp_path):
    first, second = _scripted_flight(tmp_path, 1), _scripted_flight(tmp_path, 2)
    assert len(first) > 150  # 10 s at 4 Hz and 1 Hz
    assert first == second


def test_a_client_that_sends_from_elsewhere_is_answered_where_it_sent_from(tmp_path):
    """Issue 13: a ``udpout:`` client (or a second ground station) heard nothing; ArduPilot answers the sender."""
    from mavlink.connection import mavutil

    with served(tmp_path, plant="kinematic") as (world, base):
        endpoint = world.endpoints[0]
        out = mavutil.mavlink_connection(f"udpout:127.0.0.1:{endpoint.local_port}", source_system=254,
                                         source_component=190)
        try:
            def heard():
                out.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                return out.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)

            beat = wait_until(heard, 10.0, interval_s=0.0, what="a HEARTBEAT back at the udpout client")
            assert beat.get_srcSystem() == 1 and len(endpoint.peers) == 1
        finally:
            out.close()


def test_tcp_clients_are_served_like_udp_ones(tmp_path):
    """Issue 13: users' scripts say tcp:127.0.0.1:5760; several clients at once, frames split across reads."""
    from mavlink.connection import mavutil
    from tests.bridge.bridge_harness import free_base_port

    tcp_base = free_base_port()
    with served(tmp_path, plant="kinematic", tcp_base_port=tcp_base) as (world, base):
        clients = [mavutil.mavlink_connection(f"tcp:127.0.0.1:{tcp_base + 10}", source_system=250 + i,
                                              source_component=190) for i in range(2)]
        try:
            for conn in clients:
                beat = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
                assert beat is not None and beat.get_srcSystem() == 2  # vehicle 2 on tcp_base + 10
            first = clients[0]
            first.mav.command_long_send(2, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, GUIDED, 0, 0, 0, 0, 0)
            ack = wait_for(first, lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE, types="COMMAND_ACK")
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED and world.endpoints[1].plane.guided
            # one frame written in two pieces is still one command
            gcs = new_codec(250, 190)
            frame = gcs.command_long_encode(2, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 0, 0, 0, 0, 0, 0).pack(gcs)
            first.port.send(frame[:5])
            first.port.send(frame[5:])
            wait_until(lambda: not world.endpoints[1].plane.guided, 5.0, what="MANUAL after the split frame")
        finally:
            for conn in clients:
                conn.close()
