"""A vehicle numbers its frames per channel, as ArduPilot does: a receiver that counts gaps in the sequence sees none."""

import math
import socket
import time

import pytest

from bridge.endpoint import UdpEndpoint
from bridge.streams import TCP_CHANNEL, UDP_CHANNEL
from formation.run.sitl import SitlOptions, build_world
from formation.scenario import load_scenario
from mavlink.connection import mavutil
from mavlink.dialect import mavlink, new_codec
from mission.geodetic import ned_from_geodetic
from tests.bridge.bridge_harness import client, free_base_port, served
from tests.bridge.test_bridge_loopback import _guided
from tests.bridge.test_bridge_vehicle import _plane
from tests.paths import SCENARIOS


def _udp_listener():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)
    return sock


def _frames(data: bytes) -> list:
    return new_codec(255, 190).parse_buffer(data) or []


@pytest.mark.mavlink
def test_udp_frames_count_up_and_wrap_round_and_mavutil_counts_no_loss():
    """Before this, every frame a vehicle sent carried sequence number 0: MAVProxy and mavutil counted 255 frames lost
    between any two (mavutil's ``mav_loss``), a link that looked 99.6 % lost. 300 frames: 0..255, then 0.. again."""
    probe = _udp_listener()
    port = probe.getsockname()[1]
    probe.close()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1, source_component=191)
    endpoint = UdpEndpoint(_plane(), client_port=port)
    try:
        seqs = []
        for k in range(300):  # one read per frame: 300 datagrams at once would overflow the socket's buffer
            endpoint.send([endpoint.plane.heartbeat()], k * 0.1)
            msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=2.0)
            seqs.append(msg.get_seq())
    finally:
        endpoint.close()
        conn.close()
    assert seqs == [k % 256 for k in range(300)]
    assert conn.mav_loss == 0 and conn.packet_loss() == 0


@pytest.mark.mavlink
def test_each_channel_numbers_its_own_frames(tmp_path):
    """A message streamed on one channel only is no gap on the other: UDP and TCP count apart."""
    listener = _udp_listener()
    endpoint = UdpEndpoint(_plane(), client_port=listener.getsockname()[1], tcp_port=0)
    tcp = socket.create_connection(("127.0.0.1", endpoint.tcp.port))
    try:
        deadline = time.monotonic() + 2.0
        while not endpoint.tcp.clients and time.monotonic() < deadline:
            endpoint.receive_tcp(0.0)
        assert endpoint.tcp.clients
        beat = endpoint.plane.heartbeat
        for channels in (None, frozenset({UDP_CHANNEL}), frozenset({TCP_CHANNEL}), None, frozenset({TCP_CHANNEL}),
                         frozenset({UDP_CHANNEL, TCP_CHANNEL})):
            endpoint.send([beat()], 0.0, channels)
        udp = []
        while len(udp) < 4:
            udp += [m.get_seq() for m in _frames(listener.recv(65535))]
        tcp.settimeout(2.0)
        data = b""
        while len(_frames(data)) < 5:
            data += tcp.recv(65535)
        assert [m.get_seq() for m in _frames(data)] == [0, 1, 2, 3, 4]
        assert udp == [0, 1, 2, 3]
        assert endpoint.counters.frames_out == 6
    finally:
        tcp.close()
        endpoint.close()
        listener.close()


def test_a_message_for_a_channel_nobody_is_on_is_not_framed():
    """TCP streams with no TCP client on: nothing is packed, counted or numbered for it."""
    listener = _udp_listener()
    endpoint = UdpEndpoint(_plane(), client_port=listener.getsockname()[1], tcp_port=0)
    try:
        endpoint.send([endpoint.plane.heartbeat()], 0.0, frozenset({TCP_CHANNEL}))
        endpoint.send([endpoint.plane.heartbeat()], 0.0)
        (msg,) = _frames(listener.recv(65535))
    finally:
        endpoint.close()
        listener.close()
    assert msg.get_type() == "HEARTBEAT" and msg.get_seq() == 0
    assert endpoint.counters.frames_out == 1 and mavlink.MAVLINK_MSG_ID_HEARTBEAT == msg.get_msgId()


@pytest.mark.mavlink
def test_a_vehicle_reports_the_other_aircraft_where_they_are_with_no_frame_missing(tmp_path):
    """ADSB_VEHICLE asked for on vehicle 1: the four others, each once a report, where the world flies them (within
    the 0.5 s a report may be older than the state read after it: 100 m at 200 m/s); the frames numbered without
    a gap (the reports are made once for all vehicles, ``mavlink.shared_message``)."""

    with served(tmp_path, plant="kinematic") as (world, base):
        conn = client(base)
        _guided(conn)  # the world starts
        conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE,
                                   500_000, 0, 0, 0, 0, 0)
        reports: dict[int, list] = {}
        end = time.monotonic() + 10.0
        while time.monotonic() < end and min((len(reports.get(k, [])) for k in (2, 3, 4, 5)), default=0) < 3:
            msg = conn.recv_match(type="ADSB_VEHICLE", blocking=True, timeout=0.2)
            if msg is not None:
                truth = [a.snapshot() for a in world.aircraft]
                reports.setdefault(msg.ICAO_address, []).append((msg, truth[msg.ICAO_address - 1]))
        loss = conn.mav_loss
        conn.close()
    assert sorted(reports) == [2, 3, 4, 5]
    origin = world.endpoints[0].plane.origin
    for icao, seen in reports.items():
        assert len(seen) >= 3
        for msg, snap in seen:
            north, east, _ = ned_from_geodetic(origin, msg.lat * 1e-7, msg.lon * 1e-7, msg.altitude * 1e-3)
            assert math.hypot(north - snap.north_m, east - snap.east_m) < 100.0
            assert msg.callsign == f"UAV{icao}" and msg.get_srcSystem() == 1
    assert loss == 0


def test_every_vehicle_has_its_state_before_any_vehicle_gets_its_traffic_reports(tmp_path):
    """A boundary with ADS-B reports due on every vehicle: the world sends all five states first, then the reports
    (4 each). Made vehicle by vehicle, the last vehicle's state waited for every report before it (at 100
    aircraft, 9,900 frames of a report each: the agents' answers came later at the boundaries with reports)."""
    sc = load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant="kinematic")
    world = build_world(sc, SitlOptions(out_dir=tmp_path / "tlogs", base_port=free_base_port()))
    sent: list[tuple[int, str]] = []
    try:
        for i, e in enumerate(world.endpoints):
            e.plane.channel_streams[UDP_CHANNEL].set_interval(mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, 1.0, world.time_s)
            send = e.send_streamed

            def logged(pairs, now_s, i=i, send=send):
                sent.extend((i, msg.get_type()) for msg, _ in pairs)
                return send(pairs, now_s)
            e.send_streamed = logged
        world.publish(boundary=True)
    finally:
        world.close()
    states = [k for k, (_, kind) in enumerate(sent) if kind == "GLOBAL_POSITION_INT"]
    reports = [k for k, (_, kind) in enumerate(sent) if kind == "ADSB_VEHICLE"]
    assert sorted({sent[k][0] for k in states}) == [0, 1, 2, 3, 4] and len(reports) == 5 * 4
    assert max(states) < min(reports)
