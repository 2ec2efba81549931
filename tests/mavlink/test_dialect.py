"""mavlink/: the dialect's constants, mode names, attitude, parser reset and signing, each from one place."""

import hashlib
import math

import numpy as np
import pytest
from pymavlink.generator import mavcrc

from mavlink.attitude import euler_to_quaternion, quaternion_to_euler
from mavlink.dialect import AUTOPILOT_COMPONENT, ONBOARD_COMPONENT, frame_crc, message_name, new_codec, reset_parser
from mavlink.dialect import mavlink as dialect
from mavlink.modes import ARDUPLANE_MODE_NAMES, FBWA, FIXED_WING_AUTO_MODES, GUIDED, MANUAL, mode_name
from mavlink.signing import enable_signing, refusal_reason
from mavlink.signing_key import parse_signing_key


def test_modes_are_arduplanes_numbers():
    assert (MANUAL, FBWA, GUIDED) == (0, 5, 15)  # ArduPlane's mode numbers (MAVLINK.md)
    assert mode_name(GUIDED) == "GUIDED" and mode_name(dialect.PLANE_MODE_RTL) == "RTL" and mode_name(99) == "MODE99"
    assert set(FIXED_WING_AUTO_MODES) <= set(ARDUPLANE_MODE_NAMES) and MANUAL not in FIXED_WING_AUTO_MODES


def test_components_and_codec():
    assert (AUTOPILOT_COMPONENT, ONBOARD_COMPONENT) == (1, 191)
    codec = new_codec(4, ONBOARD_COMPONENT)
    msg = new_codec(1, AUTOPILOT_COMPONENT).parse_buffer(codec.heartbeat_encode(18, 8, 0, 0, 0).pack(codec))[0]
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == (4, 191)
    with pytest.raises(ValueError, match="system id"):
        new_codec(0, 1)


def test_names_lose_their_padding():
    assert message_name(b"FMLPRED\x00\x00\x00") == "FMLPRED" and message_name("ROLL_LIMIT_DEG") == "ROLL_LIMIT_DEG"


def test_a_partial_frame_is_forgotten_after_a_reset():
    sender, receiver = new_codec(2, 1), new_codec(1, 1)
    frame = sender.heartbeat_encode(1, 3, 0, 0, 0).pack(sender)
    assert receiver.parse_buffer(frame[:10]) is None  # a partial frame waits in the parser
    reset_parser(receiver)
    assert [m.get_type() for m in receiver.parse_buffer(frame)] == ["HEARTBEAT"]


@pytest.mark.parametrize("roll, pitch, yaw", [(0.3, -0.1, 2.0), (-0.5, 0.2, -3.0), (0.0, 0.0, math.pi / 2)])
def test_attitude_round_trip(roll, pitch, yaw):
    q = euler_to_quaternion(roll, pitch, yaw)
    assert sum(x * x for x in q) == pytest.approx(1.0)
    assert quaternion_to_euler(q) == pytest.approx((roll, pitch, yaw))


def test_signing_keys_and_refusal_reasons():
    key = parse_signing_key("00" * 32)
    assert key == bytes(32)
    assert parse_signing_key("a passphrase") == hashlib.sha256(b"a passphrase").digest()
    with pytest.raises(ValueError, match="empty"):
        parse_signing_key("  ")
    signed = new_codec(255, 190)
    enable_signing(signed, key)
    frame = signed.heartbeat_encode(6, 8, 0, 0, 0).pack(signed)
    assert refusal_reason(frame, key) == "replay"           # a valid signature: refused only as a replay
    assert refusal_reason(frame, bytes(range(32))) == "bad_signature"
    plain = new_codec(255, 190)
    assert refusal_reason(plain.heartbeat_encode(6, 8, 0, 0, 0).pack(plain), key) == "unsigned"
    with pytest.raises(ValueError, match="32 bytes"):
        enable_signing(new_codec(1, 1), b"short")


def test_frame_crc_is_the_crc_pymavlink_packs(monkeypatch):
    """On a frame's bytes after its start byte, any bytes-like object, with fastcrc and without (pymavlink's x25crc)."""
    rng = np.random.default_rng(3)
    codec = new_codec(7, 191)
    for _ in range(50):
        frame = codec.debug_float_array_encode(int(rng.integers(0, 10**9)), b"FMLPRED", 1,
                                               rng.normal(size=58).tolist()).pack(codec)
        extra = bytes([dialect.MAVLink_debug_float_array_message.crc_extra])
        packed = int.from_bytes(frame[-2:], "little")
        assert frame_crc(memoryview(frame)[1:-2], extra) == frame_crc(frame[1:-2], extra) == packed
        with monkeypatch.context() as m:
            m.setattr(mavcrc, "mcrf4xx", None)
            assert frame_crc(memoryview(frame)[1:-2], extra) == packed
