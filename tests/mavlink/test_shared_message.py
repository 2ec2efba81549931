"""A message packed once and framed for many senders gives pymavlink's own frames, byte for byte."""

import random

from mavlink.dialect import mavlink, new_codec
from mavlink.shared_message import SharedMessage
from mavlink.signing import enable_signing


def _adsb(rng: random.Random):
    return mavlink.MAVLink_adsb_vehicle_message(
        rng.randrange(1, 256), rng.randrange(-900_000_000, 900_000_000), rng.randrange(-1_800_000_000, 1_800_000_000),
        mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC, rng.randrange(-1000, 20_000_000), rng.randrange(36000),
        rng.randrange(65536), rng.randrange(-32768, 32768), f"UAV{rng.randrange(256)}".encode("ascii"),
        mavlink.ADSB_EMITTER_TYPE_UAV, 0, rng.randrange(512), rng.choice([0, 0, 7700]))


def _gpi(rng: random.Random):  # trailing zero fields: MAVLink 2 trims them, the length must follow
    return mavlink.MAVLink_global_position_int_message(rng.randrange(2**32), rng.randrange(-900_000_000, 900_000_000),
                                                       0, 0, 0, 0, 0, 0, rng.choice([0, 0, 9000]))


def test_every_sender_gets_the_frame_pymavlink_would_pack():
    rng = random.Random(3)
    for make in (_adsb, _gpi):
        for _ in range(100):
            fields = rng.getstate()
            shared = SharedMessage(make(rng))
            for _ in range(6):
                codec = new_codec(rng.randrange(1, 256), rng.choice([1, 191, 190]))
                codec.seq = rng.randrange(256)
                rng_copy = random.Random()
                rng_copy.setstate(fields)
                assert shared.pack(codec) == make(rng_copy).pack(codec)


def test_the_frames_parse_back_to_the_message_from_each_sender():
    rng = random.Random(4)
    msg = _adsb(rng)
    shared = SharedMessage(msg)
    for system_id in (1, 2, 50):
        codec = new_codec(system_id, 1)
        codec.seq = system_id * 7 % 256
        (back,) = new_codec(255, 190).parse_buffer(shared.pack(codec))
        assert back.get_type() == "ADSB_VEHICLE" and back.get_srcSystem() == system_id
        assert back.get_seq() == system_id * 7 % 256
        assert (back.ICAO_address, back.lat, back.lon, back.callsign) == (msg.ICAO_address, msg.lat, msg.lon,
                                                                          msg.callsign)
    assert shared.get_type() == "ADSB_VEHICLE" and shared.ICAO_address == msg.ICAO_address


def test_a_signing_sender_gets_a_signed_frame_the_receiver_accepts():
    key = bytes(range(32))
    shared = SharedMessage(_adsb(random.Random(5)))
    plain = new_codec(2, 1)
    signer = new_codec(3, 1)
    enable_signing(signer, key)
    frame = shared.pack(signer)
    assert frame[2] & mavlink.MAVLINK_IFLAG_SIGNED and len(frame) == len(shared.pack(plain)) + 13
    receiver = new_codec(255, 190)
    enable_signing(receiver, key)
    receiver.signing.allow_unsigned_callback = lambda *_: False
    (back,) = receiver.parse_buffer(frame)
    assert back.get_type() == "ADSB_VEHICLE" and back.get_signed() and back.get_srcSystem() == 3
