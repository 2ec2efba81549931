"""Free run: a world that fell behind the wall clock reads what came in before each frame it owes."""

import time

import pytest

from formation.run.sitl import SitlOptions, build_world
from formation.scenario.loader import load_scenario
from mavlink.attitude import euler_to_quaternion
from mavlink.connection import mavutil
from mavlink.modes import GUIDED
from tests.bridge.bridge_harness import free_base_port
from tests.paths import SCENARIOS

pytestmark = pytest.mark.mavlink

MASK_ROLL_ONLY = 0b01000111


def _read_until(world, predicate, timeout_s: float = 5.0) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < end, "the world never read the command"
        world.poll(0.05)


def test_a_world_behind_the_clock_flies_the_command_that_waited(tmp_path):
    """The world is 2 s behind (its clock jumps): the roll command waiting in its socket is flown from the second
    frame it owes, and the frames flown late are counted. Read only after catching up, it was not flown at all (in
    a 50-aircraft run, where the stalls outlasted GUID_TIMEOUT, every vehicle loitered though its agent had
    answered)."""
    scenario = load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant="kinematic")
    base = free_base_port()
    world = build_world(scenario, SitlOptions(out_dir=tmp_path / "tlogs", base_port=base, lockstep=False))
    conn = None
    try:
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{base}", source_system=255, source_component=190)
        world.heartbeats()
        assert conn.wait_heartbeat(timeout=10) is not None
        plane = world.endpoints[0].plane
        assert plane.request_mode(GUIDED) == 0
        world.started = True
        conn.mav.set_attitude_target_send(0, 1, 1, MASK_ROLL_ONLY, euler_to_quaternion(0.0, 0, 0), 0, 0, 0, 0)
        _read_until(world, lambda: plane.answered_ms == 0)  # level, until GUID_TIMEOUT (3 s)
        conn.mav.set_attitude_target_send(0, 1, 1, MASK_ROLL_ONLY, euler_to_quaternion(0.3, 0, 0), 0, 0, 0, 0)
        time.sleep(0.2)  # in the world's socket, unread
        stall = [0.0]
        world.clock = lambda: time.monotonic() + stall[0]

        def stalled_now() -> bool:  # asked once a pass, after the run read its start: from then on 2 s are owed
            stall[0] = 2.0
            return False

        world.run(stalled_now, until_s=2.0)
        assert world.time_s == pytest.approx(2.0)
        assert 2.0 <= world.stats.behind_max_s < 2.5
        assert world.stats.frames_late == 39  # 40 frames owed, the first on time
        assert plane.target_roll_rad == pytest.approx(0.3, abs=1e-6)
        assert world.aircraft[0].snapshot().roll_rad > 0.2  # flown from the second frame (0.6 s roll lag)
    finally:
        if conn is not None:
            conn.close()
        world.close()
