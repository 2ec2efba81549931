"""While the world holds t = 0 for the last agents, the early ones keep getting their state (issue 14: 100 agents)."""

import time

import pytest

from tests.bridge.bridge_harness import client, served

pytestmark = [pytest.mark.mavlink, pytest.mark.slow]


def test_a_held_world_streams_the_state_at_t0_with_its_heartbeats(tmp_path):
    # two vehicles must be in GUIDED before time runs; none will be: the world holds t = 0 throughout
    with served(tmp_path, plant="kinematic", start_when_guided=2) as (world, base):
        conn = client(base)
        try:
            start = time.monotonic()
            states = []
            while time.monotonic() - start < 1.5:
                msg = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.2)
                if msg is not None:
                    states.append(msg.time_boot_ms)
            assert not world.started and world.time_s == 0.0
            assert len(states) >= 5 and set(states) == {0}  # 5 Hz, all of them the held state at t = 0
        finally:
            conn.close()
