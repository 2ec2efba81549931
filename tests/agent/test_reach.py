"""Issue 14 item 4: predictions go every step only to neighbours within reach; far ones get heartbeats, and a
controller skips them without changing anything it does."""

import socket

import numpy as np
import pytest

from agent.neighbour_link import NeighbourLink
from agent.reach import far_neighbours, heartbeat_steps
from controller.neighbours import NeighbourPrediction
from controller.nmpc import FormationNmpc
from controller.settings import NmpcSettings
from controller.vehicle_mission import VehicleMission
from mission.geometry import SlotOffset
from mission.reference import ReferenceTrajectory

RULES = FormationNmpc(NmpcSettings(max_neighbours=1), VehicleMission(
    0, SlotOffset(0.0, 0.0), ReferenceTrajectory(0.0, 0.0, 0.0, 150.0))).encounter_rules


def _prediction(vid, stamp_s, north_m, east_m=0.0, v_n=150.0):
    pts = np.array([[north_m + v_n * 0.5 * k, east_m] for k in range(6)])
    return NeighbourPrediction(vid, stamp_s, 0.5, pts, 100.0, False)


def test_the_heartbeat_keeps_a_far_neighbour_in_the_table():
    assert heartbeat_steps(3.0, 2, 0.5) == 3  # 1.5 s between, delivered up to 1.5 s late: 3 s old at most
    assert heartbeat_steps(3.0, 0, 0.5) == 5
    assert heartbeat_steps(1.0, 2, 0.5) == 1


def test_reach_is_the_encounter_radius_plus_what_both_can_close_in_the_look_ahead():
    assert RULES.reach_m(200.0) == pytest.approx(1200.0 + 2 * 200.0 * 20.0)
    newest = {1: _prediction(1, 10.0, 5000.0), 2: _prediction(2, 10.0, 20000.0), 3: _prediction(3, 0.0, 12000.0)}
    # 9.2 km of reach for fresh positions; the 10 s old one at 12 km is within 1.2 + 0.4 * 30 = 13.2 km
    assert far_neighbours(newest, np.zeros(2), 10.0, RULES, 200.0, 0.0) == frozenset({2})
    assert far_neighbours(newest, np.zeros(2), 10.0, RULES, 200.0, 30.0) == frozenset()


def _free_ports(count):
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(count)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def test_a_far_neighbour_gets_the_heartbeat_steps_only():
    near_port, far_port, own_port = _free_ports(3)
    sender = NeighbourLink(0, listen_port=own_port, peers=[("127.0.0.1", near_port), ("127.0.0.1", far_port)], seed=1,
                           max_delay_steps=0, timeout_s=3.0, peer_ids=[1, 2], heartbeat_steps=3)
    near = NeighbourLink(1, listen_port=near_port, peers=[], seed=1, max_delay_steps=0, timeout_s=30.0)
    far = NeighbourLink(2, listen_port=far_port, peers=[], seed=1, max_delay_steps=0, timeout_s=30.0)
    try:
        for k in range(7):
            sender.publish(_prediction(0, 0.5 * k, 0.0), far_ids=frozenset({2}))
        heard = {name: sorted(p.stamp_s for p in link.poll(10.0, 0.5)) for name, link in (("near", near), ("far", far))}
    finally:
        for link in (sender, near, far):
            link.close()
    assert heard["near"] == [0.5 * k for k in range(7)]
    assert heard["far"] == [0.0, 1.5, 3.0]
    assert sender.stats.held_back == 4 and sender.stats.sent == 10


def test_peer_ids_must_name_every_peer():
    with pytest.raises(ValueError, match="peer_ids"):
        NeighbourLink(0, listen_port=_free_ports(1)[0], peers=[("127.0.0.1", 1)], seed=1, max_delay_steps=0,
                      timeout_s=3.0, peer_ids=[1, 2])


@pytest.mark.parametrize("penalty", ["safe", "smooth", "paper"])
def test_a_neighbour_out_of_reach_changes_nothing_the_controller_does(penalty):
    """Heard or not, a neighbour 30 km off coming head-on at 150 m/s: the same commands, bit for bit."""
    ref = ReferenceTrajectory(0.0, 0.0, 0.0, 150.0)
    flights = []
    for hears in (True, False):
        nmpc = FormationNmpc(NmpcSettings(max_neighbours=1, penalty=penalty), VehicleMission(0, SlotOffset(0.0, 0.0), ref))
        x = np.array([-500.0, 30.0, 0.0, 150.0, 0.0])
        commands = []
        for k in range(20):
            t = 0.5 * k
            heard = [_prediction(1, t - 0.5, 30000.0 - 150.0 * t, v_n=-150.0)] if hears and k else []
            r = nmpc.step(t, x, heard)
            commands.append(r.command.copy())
            assert r.yielding_to == ()
            x = r.predicted_states[1]
        flights.append(np.array(commands))
    assert np.array_equal(flights[0], flights[1])


def test_a_neighbour_out_of_reach_is_skipped_before_any_pair_work(monkeypatch):
    import controller.avoidance as avoidance_module

    aligned = []
    real = avoidance_module.aligned_many
    monkeypatch.setattr(avoidance_module, "aligned_many",
                        lambda ps, t, n: aligned.extend(p.vehicle_id for p in ps) or real(ps, t, n))
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=2), VehicleMission(
        0, SlotOffset(0.0, 0.0), ReferenceTrajectory(0.0, 0.0, 0.0, 150.0)))
    x = np.array([0.0, 0.0, 0.0, 150.0, 0.0])
    nmpc.step(1.0, x, [_prediction(1, 0.5, 30000.0, v_n=-150.0), _prediction(2, 0.5, 5000.0, v_n=-150.0)])
    assert aligned == [2]


@pytest.mark.slow
def test_over_mavlink_far_neighbours_get_heartbeats_and_the_flight_is_the_one_process_flight(tmp_path):
    from formation.run.inprocess import fly_inprocess
    from formation.run.over_mavlink import fly_mavlink
    from formation.scenario import load_scenario
    from tests.paths import TEST_DATA

    path = tmp_path / "spread.toml"
    path.write_text((TEST_DATA / "spread_line.toml").read_text().replace("duration_s = 60.0", "duration_s = 20.0"))
    scenario = load_scenario(path)
    over = fly_mavlink(scenario, tmp_path / "work")
    alone = fly_inprocess(scenario)
    held = [int(line.split("held back ")[1].split(":")[0]) for v in range(1, 11)
            for line in (tmp_path / "work" / f"agent{v}.log").read_text().splitlines() if "held back" in line]
    assert len(held) == 10 and min(held) > 0  # every UAV has neighbours out of reach, the end ones most
    assert held[0] > held[4]
    for key in ("collisions", "rendezvous_time_s"):
        assert over.metrics[key] == alone.metrics[key]
    assert over.metrics["min_separation_m"] == pytest.approx(alone.metrics["min_separation_m"], abs=1.0)
