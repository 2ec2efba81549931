"""A lockstep period flown aircraft by aircraft is the flight frame by frame, and leaves as one datagram a vehicle."""

import socket

import numpy as np
import pytest

from bridge.datagrams import DATAGRAM_BYTES_MAX, datagrams
from formation.run.sitl import SitlOptions, build_world
from formation.scenario.loader import load_scenario
from mavlink.dialect import new_codec
from mavlink.modes import GUIDED
from sim.fleet import integrated_together
from sim.plant_process import PlantProcess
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


def _world(tmp_path, name, plant_process=False):
    sc = load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant="jsbsim")
    return build_world(sc, SitlOptions(out_dir=tmp_path / name, base_port=free_base_port(),
                                       plant_process=plant_process))


def _guided(world, roll_rad: float, airspeed_m_s: float) -> None:
    """Every vehicle in GUIDED with a roll and an airspeed target, as its agent's commands would leave it."""
    for e in world.endpoints:
        e.plane.request_mode(GUIDED)
        e.plane.target_roll_rad = roll_rad
        e.plane.target_airspeed_m_s = airspeed_m_s
        e.plane.holding = False
        e.plane.override_until_s = 1e9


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
        one_by_one.close()
        frame_by_frame.close()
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
        world.close()


@pytest.mark.parametrize("plant", ["kinematic", "jsbsim"])
def test_the_snapshots_a_frame_returns_are_the_aircraft_until_the_next_frame(tmp_path, plant):
    """Free run reuses them for the next frame's commands: nothing but a frame moves an aircraft (a command moves
    its vehicle; a gain set by PARAM_SET moves nothing until JSBSim runs)."""
    sc = load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant=plant)
    world = build_world(sc, SitlOptions(out_dir=tmp_path, base_port=free_base_port(), plant_process=False))
    try:
        snapshots = None
        for k in range(12):
            snapshots = world.step_frame(snapshots)
            if plant == "jsbsim" and k == 5:
                world.aircraft[0].set_gain("roll_kp", 2 * world.aircraft[0].gain("roll_kp"))
            assert snapshots == [a.snapshot() for a in world.aircraft]
    finally:
        world.close()


@pytest.mark.jsbsim
def test_jsbsim_aircraft_in_a_plant_process_fly_the_same_world_byte_for_byte(tmp_path):
    """Lockstep, every vehicle in GUIDED: periods begun in the child at once (steady commands), a period whose
    GUIDED timeout falls inside it (frame by frame in the child), a gain written by PARAM_SET's way in between:
    the same tlogs, the same paths and states as the aircraft flown in this process."""
    if not PlantProcess.worthwhile():
        pytest.skip("no fork or no second core here: the world flies its aircraft itself")
    here, child = _world(tmp_path, "here"), _world(tmp_path, "child", plant_process=True)
    try:
        assert here.plants is None and child.plants is not None
        paths_here, paths_child = _observed(here), _observed(child)
        for world in (here, child):
            _guided(world, 0.2, 160.0)
        for k in range(6):
            if k == 2:  # vehicle 3's GUIDED timeout inside the third period: it starts holding at t = 1.25 s
                for world in (here, child):
                    world.endpoints[2].plane.override_until_s = 1.2
            if k == 4:
                for world in (here, child):
                    plane = world.endpoints[0].plane
                    plane.parameters.assign("FML_ROLL_P", 2 * plane.parameters.value("FML_ROLL_P"))
            here.step_period()
            child.step_period()
        assert here.endpoints[2].plane.holding and child.endpoints[2].plane.holding
        for a, b in zip(paths_here, paths_child):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(here.aircraft, child.aircraft):
            np.testing.assert_array_equal(a.state, b.state)
            assert a.snapshot() == b.snapshot()
    finally:
        here.close()
        child.close()
    for i in range(1, 6):
        assert (tmp_path / "here" / f"vehicle{i}.tlog").read_bytes() == (tmp_path / "child" / f"vehicle{i}.tlog").read_bytes()


@pytest.mark.jsbsim
def test_a_gain_written_to_the_child_changes_its_flight(tmp_path):
    """The write reaches the aircraft in the child: with the roll gain doubled it flies otherwise (the test above
    would also pass if no write reached either world)."""
    if not PlantProcess.worthwhile():
        pytest.skip("no fork or no second core here")
    worlds = [_world(tmp_path, "same", plant_process=True), _world(tmp_path, "doubled", plant_process=True)]
    try:
        for world in worlds:
            _guided(world, 0.2, 160.0)
        plane = worlds[1].endpoints[0].plane
        plane.parameters.assign("FML_ROLL_P", 2 * plane.parameters.value("FML_ROLL_P"))
        for world in worlds:
            for _ in range(2):
                world.step_period()
        same, doubled = (w.aircraft[0].snapshot() for w in worlds)
        assert same.roll_rad != doubled.roll_rad
        assert worlds[0].aircraft[1].snapshot() == worlds[1].aircraft[1].snapshot()  # the others untouched
    finally:
        for world in worlds:
            world.close()
