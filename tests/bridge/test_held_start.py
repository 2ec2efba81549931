"""While the world holds t = 0 for the last agents, the early ones keep getting their state (issue 14: 100 agents)."""

import time
from dataclasses import replace

import pytest

from formation.run.sitl import SitlOptions, build_world
from formation.scenario.loader import load_scenario
from mavlink.modes import GUIDED
from mavlink.tlog import read_tlog
from mission.sensors import SensorParams
from tests.bridge.bridge_harness import client, free_base_port, served
from tests.paths import SCENARIOS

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


def test_the_start_repeats_the_held_state_with_noisy_sensors(tmp_path):
    # every t = 0 ATTITUDE (the hold's and the start's) is the one sensed when the hold began: an agent answers
    # whichever it got first, so sampling the sensors again at the start made a run depend on that race
    scenario = replace(load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant="kinematic"),
                       sensors=SensorParams(attitude_noise_rad=0.01))
    world = build_world(scenario, SitlOptions(out_dir=tmp_path, base_port=free_base_port(),
                                              start_when_guided=scenario.vehicles))
    try:
        for e in world.endpoints:
            e.plane.mode = GUIDED
        assert world._wait_for_start(lambda: False) and world.started
        for _ in range(5):  # to t = 0.25, ATTITUDE's next time at its default 4 Hz: sensed anew (the noise is on)
            world.step_frame()
    finally:
        world.close()
    records, _ = read_tlog(tmp_path / "vehicle1.tlog", {"ATTITUDE"})
    rolls = [(r.message.time_boot_ms, r.message.roll) for r in records]
    at_zero = [roll for ms, roll in rolls if ms == 0]
    assert len(at_zero) == 2 and at_zero[0] == at_zero[1]  # the hold's and the start's: one sample
    later = [roll for ms, roll in rolls if ms > 0]
    assert later and later[0] != at_zero[0]


def test_a_vehicle_in_guided_gets_no_held_state_until_the_world_starts(tmp_path):
    # its agent's first step is then on the start's t = 0, when every agent (and its neighbour port) is up
    scenario = load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant="kinematic")
    world = build_world(scenario, SitlOptions(out_dir=tmp_path, base_port=free_base_port(),
                                              start_when_guided=scenario.vehicles))
    waited = {"passes": 0}

    def stop_after_a_while() -> bool:
        waited["passes"] += 1
        return waited["passes"] > 30  # about 1.5 s of the hold's 50 ms polls

    try:
        world.endpoints[0].plane.mode = GUIDED
        assert not world._wait_for_start(stop_after_a_while)
    finally:
        world.close()
    in_guided, _ = read_tlog(tmp_path / "vehicle1.tlog", {"GLOBAL_POSITION_INT", "HEARTBEAT"})
    waiting, _ = read_tlog(tmp_path / "vehicle2.tlog", {"GLOBAL_POSITION_INT"})
    kinds = [r.message.get_type() for r in in_guided]
    assert kinds.count("GLOBAL_POSITION_INT") == 1 and kinds.count("HEARTBEAT") >= 10  # the hold's first publish
    assert len(waiting) >= 5  # the held state at 5 Hz, besides the first publish
