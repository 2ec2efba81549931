"""A signed world attacked by a third process: unsigned, wrongly signed, replayed and poisoned-time-stamp frames
change nothing, each refusal is counted by its kind, and the genuine station keeps control (issue 12)."""

import socket
import struct
import time

import pytest

from mavlink.dialect import mavlink, new_codec
from mavlink.signing import enable_signing
from tests.bridge.bridge_harness import served
from tests.waiting import wait_until

pytestmark = pytest.mark.mavlink
KEY = bytes(range(32))


def _forged(frame: bytes, timestamp: int) -> bytes:
    """``frame`` with a random signature and ``timestamp`` (the attack on pymavlink's replay state)."""
    out = bytearray(frame)
    out[-6:] = bytes(6)
    out[-12:-6] = struct.pack("<Q", timestamp)[:6]
    return bytes(out)


def test_a_third_process_changes_nothing_and_every_refusal_is_counted(tmp_path):
    with served(tmp_path, plant="kinematic", signing_key=KEY, lockstep=False, start_when_guided=0) as (world, base):
        plane, endpoint = world.endpoints[0].plane, world.endpoints[0]
        vehicle_addr = ("127.0.0.1", endpoint.local_port)
        station = new_codec(255, 190)
        enable_signing(station, KEY)
        attacker = new_codec(255, 190)  # the station's ids, no key: what a spoofer would send
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            genuine = station.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 15).pack(station)
            sock.sendto(genuine, vehicle_addr)
            wait_until(lambda: plane.mode == 15, 5.0, what="the genuine station's GUIDED")
            sock.sendto(genuine, vehicle_addr)  # replayed
            sock.sendto(attacker.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0).pack(attacker),
                        vehicle_addr)  # unsigned MANUAL
            signed_other = new_codec(255, 190)
            enable_signing(signed_other, bytes(32))  # signed, with the wrong key
            sock.sendto(signed_other.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0).pack(signed_other),
                        vehicle_addr)
            poisoned = _forged(station.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0).pack(station),
                               2**48 - 1)
            sock.sendto(poisoned, vehicle_addr)  # fake signature, time stamp at the end of time
            refused = endpoint.counters.refused
            wait_until(lambda: sum(refused.values()) >= 4, 5.0, what="four refusals counted")
            assert plane.mode == 15  # none of them took the vehicle out of GUIDED
            assert refused["replay"] == 1 and refused["unsigned"] == 1 and refused["bad_signature"] == 2
            time.sleep(0.1)
            sock.sendto(station.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5).pack(station),
                        vehicle_addr)  # the genuine station, after the poisoned time stamp: still heard
            wait_until(lambda: plane.mode == 5, 5.0, what="the genuine station's FBWA after the attack")
        finally:
            sock.close()
