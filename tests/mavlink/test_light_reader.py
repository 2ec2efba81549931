"""The light reader gives the messages pymavlink's UDP link gives, in the same order, from any datagrams."""

import random
import socket
import time

import pytest

from mavlink.connection import mavutil
from mavlink.dialect import mavlink, new_codec
from mavlink.light_reader import LightMessage, LightReader
from mavlink.signing import enable_signing

LIGHT = (mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_ATTITUDE,
         mavlink.MAVLINK_MSG_ID_VFR_HUD, mavlink.MAVLINK_MSG_ID_WIND)


def _free_port() -> int:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    return port


def _messages(codec, rng: random.Random) -> list:
    """One of each kind the vehicle sends an agent, random fields (zeros at the end too: trimmed payloads)."""
    return [
        codec.adsb_vehicle_encode(rng.randrange(1, 100), rng.randrange(-10**9, 10**9), rng.randrange(-10**9, 10**9),
                                  1, rng.randrange(10**7), rng.randrange(36000), rng.randrange(65536),
                                  rng.randrange(-32768, 32768), f"UAV{rng.randrange(100)}".encode(), 14, 0,
                                  rng.randrange(512), rng.choice([0, 7700])),
        codec.global_position_int_encode(rng.randrange(10**9), rng.randrange(-10**9, 10**9),
                                         rng.randrange(-10**9, 10**9), rng.randrange(10**7), 0, rng.randrange(-999, 999),
                                         rng.randrange(-999, 999), 0, rng.choice([0, 9000])),
        codec.attitude_encode(rng.randrange(10**9), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3), 0.0,
                              0.0, rng.choice([0.0, 0.25])),
        codec.heartbeat_encode(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 217, 15, 4),
        codec.vfr_hud_encode(rng.uniform(100, 200), rng.uniform(100, 200), rng.randrange(360), 50, 3000.0, 0.0),
        codec.wind_encode(rng.uniform(0, 360), rng.uniform(0, 20), 0.0),
        codec.statustext_encode(6, b"GUIDED", 0, 0),
    ]


def _datagrams(rng: random.Random, codec) -> list[bytes]:
    """Datagrams of 1-12 whole frames each, numbered as a vehicle numbers them; some spoilt on purpose."""
    out = []
    for k in range(120):
        frames = []
        for _ in range(rng.randrange(1, 13)):
            msg = rng.choice(_messages(codec, rng))
            frames.append(msg.pack(codec))
            codec.seq = (codec.seq + 1) % 256
        data = bytearray(b"".join(frames))
        spoil = k % 10
        if spoil == 1:
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)  # a damaged byte anywhere
        elif spoil == 2:
            data = data[:rng.randrange(1, len(data))]  # a truncated tail
        elif spoil == 3:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40))) + bytes(data)  # garbage first
        out.append(bytes(data))
    return out


def _read_all(read, count: int) -> list:
    got, end = [], time.monotonic() + 5.0
    while time.monotonic() < end:
        msg = read()
        if msg is None:
            if len(got) >= count:
                time.sleep(0.05)
                msg = read()
                if msg is None:
                    break
            continue
        got.append(msg)
    return got


def _summary(msg) -> tuple:
    return msg.get_type(), msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq(), msg.to_dict()


def _intact(messages: list) -> list:
    return [_summary(m) for m in messages if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN")]


@pytest.mark.mavlink
@pytest.mark.parametrize("seed", [8, 31, 69])
def test_the_same_messages_as_pymavlink_in_the_same_order_clean_and_spoilt(seed):
    """Intact messages: the same, in the same order. Damaged bytes: BAD_DATA (or UNKNOWN) on both, cut where
    pymavlink's resynchronisation cuts them (seeds 31 and 69 cut them differently: mavutil feeds pymavlink a
    message's worth at a time)."""
    rng = random.Random(seed)
    datagrams = _datagrams(rng, new_codec(3, 1))
    ports = [_free_port(), _free_port()]
    plain = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports[0]}", source_system=3, source_component=191)
    light_conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports[1]}", source_system=3, source_component=191)
    reader = LightReader(light_conn, LIGHT)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        expected, got = [], []
        for i in range(0, len(datagrams), 10):  # ten at a time: within the sockets' buffers
            for data in datagrams[i:i + 10]:
                for port in ports:
                    sender.sendto(data, ("127.0.0.1", port))
            expected += _read_all(lambda: plain.recv_match(blocking=False), 1)
            got += _read_all(lambda: reader.recv_match(blocking=False), 1)
    finally:
        sender.close()
        plain.close()
        light_conn.close()
    assert _intact(got) == _intact(expected) and len(_intact(expected)) > 400
    assert all(sum(m.get_type() == "BAD_DATA" for m in run) > 5 for run in (expected, got))
    assert 0.35 * len(got) < reader.light < len(got)  # the clean datagrams' (7 in 10) light kinds (5 of 7) light
    assert sum(isinstance(m, LightMessage) for m in got) == reader.light
    assert light_conn.mav_count - light_conn.mav_loss > 0.9 * (plain.mav_count - plain.mav_loss)


@pytest.mark.mavlink
def test_a_type_filter_and_blocking_read_as_mavutil():
    port = _free_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=3, source_component=191)
    reader = LightReader(conn, LIGHT)
    codec = new_codec(3, 1)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        selects = []
        real_select = conn.select
        conn.select = lambda timeout: selects.append(timeout) or real_select(timeout)
        start = time.monotonic()
        assert reader.recv_match(type="ATTITUDE", blocking=True, timeout=0.2) is None
        assert time.monotonic() - start >= 0.2
        assert len(selects) <= 2  # one wait to the timeout (halving the wait each time took 20: a wake-up each)
        frames = [m.pack(codec) for m in _messages(codec, random.Random(2))]
        sender.sendto(b"".join(frames), ("127.0.0.1", port))
        attitude = reader.recv_match(type="ATTITUDE", blocking=True, timeout=2.0)
        assert isinstance(attitude, LightMessage) and attitude.get_type() == "ATTITUDE"
        heartbeat = reader.recv_match(type=["HEARTBEAT"], blocking=True, timeout=2.0)
        assert heartbeat.get_type() == "HEARTBEAT" and not isinstance(heartbeat, LightMessage)
        assert reader.recv_match(blocking=False).get_type() == "VFR_HUD"  # the ADS-B report and GPI passed over
    finally:
        sender.close()
        conn.close()


@pytest.mark.mavlink
def test_a_signing_link_is_read_by_pymavlink_alone():
    """With signing on, unsigned frames must be refused: pymavlink decides, nothing is decoded lightly."""
    key = bytes(range(32))
    port = _free_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=3, source_component=191)
    enable_signing(conn.mav, key)
    reader = LightReader(conn, LIGHT)
    signed, unsigned = new_codec(3, 1), new_codec(3, 1)
    enable_signing(signed, key)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        rng = random.Random(4)
        sender.sendto(_messages(unsigned, rng)[2].pack(unsigned), ("127.0.0.1", port))
        sender.sendto(_messages(signed, rng)[2].pack(signed), ("127.0.0.1", port))
        got = _read_all(lambda: reader.recv_match(blocking=False), 1)
    finally:
        sender.close()
        conn.close()
    assert [m.get_type() for m in got if m.get_type() != "BAD_DATA"] == ["ATTITUDE"]
    assert got[-1].get_signed() and reader.light == 0
