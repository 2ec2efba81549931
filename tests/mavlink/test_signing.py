"""A forged frame cannot poison the replay state of a signed link (issue 12, item 2)."""

import struct

import pytest

from mavlink.dialect import mavlink, new_codec, reset_parser
from mavlink.signing import enable_signing

KEY = bytes(range(32))


def heartbeat(codec):
    return bytearray(codec.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(codec))


def forged(frame: bytearray, timestamp: int) -> bytes:
    """``frame`` with its signature's time stamp replaced (the signature itself left as it was: invalid now)."""
    out = bytearray(frame)
    out[-12:-6] = struct.pack("<Q", timestamp)[:6]
    return bytes(out)


def accepted(codec, data: bytes) -> bool:
    messages = codec.parse_buffer(data) or []
    reset_parser(codec)
    return any(not isinstance(m, mavlink.MAVLink_bad_data) for m in messages)


@pytest.mark.parametrize("used_before", [True, False], ids=["stream in use", "stream not used yet"])
def test_a_forged_timestamp_does_not_lock_the_real_sender_out(used_before):
    vehicle = new_codec(1, 1)
    enable_signing(vehicle, KEY)
    station = new_codec(255, 190)
    enable_signing(station, KEY)
    first = heartbeat(station)
    if used_before:
        assert accepted(vehicle, bytes(first))
    assert not accepted(vehicle, forged(first, 2**48 - 1))  # fake signature, time stamp at the end of time
    assert accepted(vehicle, bytes(heartbeat(station)))  # the genuine station is still heard


def test_a_replayed_genuine_frame_is_still_refused():
    vehicle = new_codec(1, 1)
    enable_signing(vehicle, KEY)
    station = new_codec(255, 190)
    enable_signing(station, KEY)
    frame = bytes(heartbeat(station))
    assert accepted(vehicle, frame)
    assert not accepted(vehicle, frame)


@pytest.mark.parametrize("digits", [63, 65])
def test_a_hex_key_with_a_digit_too_many_or_too_few_is_refused_not_hashed(digits):
    from mavlink.signing_key import parse_signing_key

    with pytest.raises(ValueError, match=f"64 digits, this one {digits}"):
        parse_signing_key("a" * digits)
    assert len(parse_signing_key("a" * 64)) == 32 and parse_signing_key("a" * 64) == bytes.fromhex("a" * 64)


def test_a_key_file_readable_by_others_is_warned_about(tmp_path, capsys):
    from formation.cli.mavlink_commands import _signing_key

    path = tmp_path / "key"
    path.write_text("ab" * 32, encoding="utf-8")
    path.chmod(0o600)
    assert _signing_key(str(path), None) == bytes.fromhex("ab" * 32)
    assert capsys.readouterr().err == ""
    path.chmod(0o644)
    _signing_key(str(path), None)
    assert "readable by other users" in capsys.readouterr().err
