"""A flood on one vehicle's port does not silence the others, and what the kernel drops is counted (issue 12, item 1)."""

import subprocess
import sys
import time

import pytest

from bridge.endpoint import MAX_DATAGRAMS_PER_PASS
from mavlink.dialect import mavlink, new_codec
from tests.bridge.bridge_harness import client, served

pytestmark = [pytest.mark.mavlink, pytest.mark.slow]

FLOOD = """
import socket, sys
raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
target, frame = ("127.0.0.1", int(sys.argv[1])), bytes.fromhex(sys.argv[2])
while True:
    raw.sendto(frame, target)
"""


def test_a_flood_on_vehicle_1_leaves_vehicle_2_talking(tmp_path):
    with served(tmp_path, plant="kinematic") as (world, base):
        second = client(base + 10)  # vehicle 2's telemetry
        port = world.endpoints[0].local_port
        gcs = new_codec(255, 190)
        beat = gcs.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(gcs)
        # another process, as fast as it can: a thread here would share the bridge's GIL and be too slow
        flooders = [subprocess.Popen([sys.executable, "-c", FLOOD, str(port), beat.hex()]) for _ in range(2)]
        longest, last, end = 0.0, time.monotonic(), time.monotonic() + 4.0
        try:
            while time.monotonic() < end:
                if second.recv_match(blocking=True, timeout=0.1) is not None:
                    now = time.monotonic()
                    longest, last = max(longest, now - last), now
        finally:
            for flooder in flooders:
                flooder.kill()
                flooder.wait(timeout=5)
        counters = world.endpoints[0].counters
        assert longest < 1.5, f"vehicle 2 was silent for {longest:.2f} s"  # its 1 Hz heartbeat at least
        assert counters.capped_passes > 0  # the flood was read MAX_DATAGRAMS_PER_PASS at a time
        assert counters.datagrams_in >= MAX_DATAGRAMS_PER_PASS
        if world.endpoints[0]._ancillary:  # Linux's SO_RXQ_OVFL: the kernel counts what the full buffer dropped
            assert counters.datagrams_dropped > 0
        second.close()
