"""A lockstep period flown aircraft by aircraft is the flight frame by frame, and leaves as one datagram a vehicle."""

import socket

import numpy as np
import pytest

from bridge.datagrams import DATAGRAM_BYTES_MAX, datagrams
from formation.run.sitl import SitlOptions, build_world
from formation.scenario.loader import load_scenario
from mavlink.dialect import new_codec
from sim.fleet import integrated_together
from tests.bridge.bridge_harness import free_base_port
from tests.paths import SCENARIOS


def test_datagrams_hold_whole_frames_in_order_within_the_limit():
    frames = [bytes([i]) * n for i, n in enumerate([100, 280, 500, 700, 12, 1472, 3000, 1])]
    out = list(datagrams(frames))
    assert b"".join(out) == b"".join(frames)
    assert all(len(d) <= DATAGRAM_BYTES_MAX or len(d) == 3000 for d in out)  # a frame too large goes alone
    assert [len(d) for d in out] == [880, 712, 1472, 3000, 1]
    assert list(datagrams([])) == []
    with pytest.raises(ValueError, match="limit"):
        list(datagrams(frames, 0))


def _world(tmp_path, name):
    sc = load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant="jsbsim")
    return build_world(sc, SitlOptions(out_dir=tmp_path / name, base_port=free_base_port()))


def _observed(world):
    paths = []
    observe = world.truth.observe_step
    world.truth.observe_step = lambda path: (paths.append(np.array(path)), observe(path))
    return paths


def test_a_period_aircraft_by_aircraft_is_the_flight_frame_by_frame(tmp_path):
    one_by_one, frame_by_frame = _world(tmp_path, "a"), _world(tmp_path, "b")
    try:
        assert not integrated_together(one_by_one.aircraft, one_by_one.native)  # JSBSim: each advances alone
        paths_a, paths_b = _observed(one_by_one), _observed(frame_by_frame)
        for _ in range(3):
            one_by_one.step_period()
            for _ in range(one_by_one.settings.frames_per_period):
                frame_by_frame.step_frame()
        assert one_by_one.time_s == frame_by_frame.time_s == 1.5
        assert one_by_one.stats.control_steps == frame_by_frame.stats.control_steps == 3
        for a, b in zip(paths_a, paths_b):
            assert a.shape == b.shape == (61, 5, 2)
            np.testing.assert_array_equal(a, b)
        for a, b in zip(one_by_one.aircraft, frame_by_frame.aircraft):
            np.testing.assert_array_equal(a.state, b.state)
    finally:
        for e in one_by_one.endpoints + frame_by_frame.endpoints:
            e.close()
    for i in range(1, 6):  # every frame sent, at the same simulated time, in the same order
        assert (tmp_path / "a" / f"vehicle{i}.tlog").read_bytes() == (tmp_path / "b" / f"vehicle{i}.tlog").read_bytes()


def test_a_lockstep_period_leaves_as_one_datagram_per_vehicle(tmp_path):
    world = _world(tmp_path, "c")
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(world.endpoints[0].client)
    client.setblocking(False)
    try:
        world.step_period()
        received = []
        while True:
            try:
                received.append(client.recv(65535))
            except BlockingIOError:
                break
        assert len(received) == 1 and len(received[0]) <= DATAGRAM_BYTES_MAX
        messages = new_codec(255, 190).parse_buffer(received[0])
        assert len(messages) == world.endpoints[0].counters.frames_out > 3
        boundary = [m for m in messages if m.get_type() == "GLOBAL_POSITION_INT"]
        assert boundary[-1].time_boot_ms == 500  # the period's state at its boundary, last
    finally:
        client.close()
        for e in world.endpoints:
            e.close()


@pytest.mark.parametrize("plant", ["kinematic", "jsbsim"])
def test_the_snapshots_a_frame_returns_are_the_aircraft_until_the_next_frame(tmp_path, plant):
    """Free run reuses them for the next frame's commands: nothing but a frame moves an aircraft (a command moves
    its vehicle; a gain set by PARAM_SET moves nothing until JSBSim runs)."""
    sc = load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant=plant)
    world = build_world(sc, SitlOptions(out_dir=tmp_path, base_port=free_base_port()))
    try:
        snapshots = None
        for k in range(12):
            snapshots = world.step_frame(snapshots)
            if plant == "jsbsim" and k == 5:
                world.aircraft[0].set_gain("roll_kp", 2 * world.aircraft[0].gain("roll_kp"))
            assert snapshots == [a.snapshot() for a in world.aircraft]
    finally:
        for e in world.endpoints:
            e.close()
