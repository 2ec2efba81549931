"""NMPC agents over MAVLink and UDP: delays on the wire, the priority rule between processes, runs."""

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from agent.neighbour_link import LinkFaults, NeighbourLink
from controller.neighbours import NeighbourPrediction
from controller.nmpc import FormationNmpc
from controller.vehicle_mission import VehicleMission
from formation.run.over_mavlink import RunFailure, _Process, fly_mavlink
from formation.scenario.loader import load_scenario
from mission.delays import delay_steps
from mission.geometry import SlotOffset
from mission.reference import ReferenceTrajectory
from sim.kinematic_plant import KinematicAircraft
from tests.bridge.bridge_harness import SCENARIOS, free_base_port, served
from tests.waiting import wait_until

pytestmark = pytest.mark.mavlink  # every test here opens sockets; the slow ones also spawn the bridge and agents

ARROW = SCENARIOS / "paper_arrow.toml"


def _links(n, base, seed=3, d_max=2, **kw):
    return [NeighbourLink(i, listen_port=base + i, peers=[("127.0.0.1", base + j) for j in range(n) if j != i],
                          seed=seed, max_delay_steps=d_max, timeout_s=3.0, **kw) for i in range(n)]


def _received(link, now_s, ts):
    """Take in what has arrived (releasing only what is due at ``now_s``); how many predictions came so far."""
    link.poll(now_s, ts)
    return link.stats.received


def _prediction(vid, k, ts=0.5):
    pos = np.array([[100.0 * vid + s, 10.0 * k] for s in range(6)])
    return NeighbourPrediction(vid, k * ts, ts, pos, 12.34, False)


def test_a_prediction_arrives_exactly_d_k_steps_late_over_udp():
    a, b = _links(2, free_base_port())
    try:
        for k in range(20):
            a.publish(_prediction(0, k))
        # taken in (as at 9.5 s, when all 20 are plausible) but not released: release happens in poll
        wait_until(lambda: b.take_in(9.5, 0.5) == 20, 5.0, what="the 20 predictions on loopback")
        first_seen, heard_at_10_s = {}, None
        for m in range(0, 30):
            heard = b.poll(m * 0.5, 0.5)
            if m == 20:
                heard_at_10_s = heard
            for p in heard:
                first_seen.setdefault(round(p.stamp_s / 0.5), m)
        expected = {k: k + 1 + delay_steps(3, 0, 1, k, 2) for k in range(20)}
        # a newer prediction can overtake an older, more delayed one: the table keeps both, in stamp order
        for k, m in first_seen.items():
            assert m == expected[k], (k, m, expected[k])
        assert len(first_seen) == 20
        assert sorted(set(b.stats.delays)) == [0, 1, 2]  # every d in [0, d_max] was drawn
        assert {p.vehicle_id for p in heard_at_10_s} == {0} and heard_at_10_s[-1].stamp_s == max(
            p.stamp_s for p in heard_at_10_s)
        assert heard_at_10_s[-1].distance_error_m == pytest.approx(12.34)  # the error, as whole cm
        assert b.poll(15.0, 0.5) == []  # 5.5 s after the last stamp: older than the 3 s timeout, dropped
    finally:
        a.close()
        b.close()


def test_loss_and_duplication_are_injected_and_counted():
    base = free_base_port()
    sender = NeighbourLink(0, listen_port=base, peers=[("127.0.0.1", base + 1)], seed=1, max_delay_steps=0, timeout_s=3.0)
    lossy = NeighbourLink(1, listen_port=base + 1, peers=[], seed=1, max_delay_steps=0, timeout_s=3.0,
                          faults=LinkFaults(loss=0.3, duplicate=0.3))
    try:
        for k in range(200):
            sender.publish(_prediction(0, k))
            if k % 20 == 19:  # taken in by 20s, as an agent polls between publications
                wait_until(lambda: _received(lossy, 1000.0, 0.5) == k + 1, 5.0, what=f"predictions 0..{k} on loopback")
        s = lossy.stats
        assert s.received == 200 and 30 < s.lost < 90 and 20 < s.duplicated < 80
        assert s.released == s.received - s.lost + s.duplicated
    finally:
        sender.close()
        lossy.close()


def test_two_agents_head_on_avoid_each_other_by_the_priority_rule_over_udp():
    """Two UAVs flying at each other 30 m apart laterally; each NMPC hears the other only over UDP.

    At 300 m/s of closing speed the paper's 2 d_D = 400 m leaves 1.3 s, less than the roll-in
    takes: no controller can open 40 m in that time. The protected radius is 1 km here (6.7 s).
    """
    base = free_base_port()
    scenario = load_scenario(ARROW)
    settings = replace(scenario.nmpc, safety=replace(scenario.nmpc.safety, protected_radius_m=1000.0))
    ts = settings.sample_time_s
    # each tracks its own reference point along the same line, in opposite directions
    east = ReferenceTrajectory(0.0, 0.0, math.pi / 2, 150.0, (), 0.035)
    west = ReferenceTrajectory(30.0, 6000.0, -math.pi / 2, 150.0, (), 0.035)
    missions = [VehicleMission(0, SlotOffset(0.0, 0.0), east, ()), VehicleMission(1, SlotOffset(0.0, 0.0), west, ())]
    planes = [KinematicAircraft(np.array([0.0, 0.0, math.pi / 2, 150.0, 0.0]), scenario.plant),
              KinematicAircraft(np.array([30.0, 6000.0, -math.pi / 2, 150.0, 0.0]), scenario.plant)]
    nmpcs = [FormationNmpc(settings, m) for m in missions]
    links = _links(2, base, seed=1, d_max=scenario.delay_max_steps)
    closest, yielded = np.inf, [0, 0]
    lag = settings.priority_lag_steps  # before a common stamp is heard, both yield (safe mode's start-up)
    try:
        for k in range(int(40 / ts)):
            t = k * ts
            results = []
            for i in range(2):
                results.append(nmpcs[i].step(t, planes[i].state.copy(), links[i].poll(t, ts)))
                links[i].publish(nmpcs[i].prediction_message(t, results[i]))
                yielded[i] += bool(results[i].yielding_to) and k >= lag
            # loopback delivery before the next step (taking them in at t releases nothing: they are due at t + Ts)
            wait_until(lambda: all(_received(link, t, ts) >= k + 1 for link in links), 5.0, interval_s=0.001,
                       what=f"both predictions of step {k} on loopback")
            paths = [planes[i].advance(results[i].command, ts)[:, :2] for i in range(2)]
            closest = min(closest, float(np.linalg.norm(paths[0] - paths[1], axis=1).min()))
    finally:
        for link in links:
            link.close()
    assert closest > 2 * settings.safety.collision_radius_m  # no collision: they passed each other
    assert min(yielded) == 0 < max(yielded)  # exactly one of them yielded: the priority rule, not both
    assert links[0].stats.received > 0 and links[1].stats.received > 0


def _short_scenario(tmp_path: Path, duration_s: float, extra: str = "") -> Path:
    text = ARROW.read_text(encoding="utf-8").replace("duration_s = 200.0", f"duration_s = {duration_s}")
    path = tmp_path / "short.toml"
    path.write_text(text + extra, encoding="utf-8")
    return path


@pytest.mark.slow
def test_mavlink_run_meets_the_paper_bars_and_is_deterministic(paper_arrow_mavlink, tmp_path):
    scenario, _, first = paper_arrow_mavlink  # shared with tests/formation/test_logs.py
    second = fly_mavlink(scenario, tmp_path / "again")
    m = first.metrics
    assert m["transport"] == "mavlink" and m["missed_deadlines"] == 0
    assert m["collisions"] == 0 and m["obstacle_incursions"] == 0 and m["command_violations"] == 0
    assert m["rendezvous_time_s"] is not None and m["rendezvous_time_s"] <= 150 and m["formation_error_max_m"] <= 60
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_time_s", "solver")}  # noqa: E731
    assert strip(first.metrics) == strip(second.metrics)
    assert np.array_equal(first.record.state, second.record.state)


@pytest.mark.slow
def test_mavlink_and_inprocess_fly_within_a_metre_of_each_other(paper_arrow_mavlink, paper_arrow_inprocess):
    _, _, first = paper_arrow_mavlink
    inproc = paper_arrow_inprocess  # the same paper_arrow.toml, shared with tests/formation/test_paper_scenarios.py
    assert first.record.state.shape == inproc.record.state.shape
    gap = np.linalg.norm(first.record.state[:, :, :2] - inproc.record.state[:, :, :2], axis=2)
    assert gap.max() < 1.0, f"largest gap {gap.max():.3f} m at step {np.unravel_index(gap.argmax(), gap.shape)}"


@pytest.mark.slow
def test_runs_with_d_max_0_and_4_differ(tmp_path):
    path = _short_scenario(tmp_path, 60.0)
    runs = [fly_mavlink(load_scenario(path).with_overrides(delay_max_steps=d), tmp_path / f"d{d}") for d in (0, 4)]
    assert runs[0].record.state.shape == runs[1].record.state.shape  # same steps: they differ in what was flown
    assert not np.array_equal(runs[0].record.state, runs[1].record.state)
    assert all(r.metrics["missed_deadlines"] == 0 for r in runs)


@pytest.mark.slow
def test_a_failed_agent_stops_the_run_with_its_name_and_leaves_no_process(tmp_path, monkeypatch):
    started = []
    real_init = _Process.__init__

    def init(self, name, argv, log_path, **how):
        if name == "agent 2":
            argv = [sys.executable, "-c", "import sys; print('UAV2: cannot fly today'); sys.exit(7)"]
        real_init(self, name, argv, log_path, **how)
        started.append(self)

    monkeypatch.setattr(_Process, "__init__", init)
    with pytest.raises(RunFailure, match=r"agent 2 exited with status 7: UAV2: cannot fly today"):
        fly_mavlink(load_scenario(_short_scenario(tmp_path, 20.0)), tmp_path / "work")
    assert len(started) == 6
    for p in started:
        assert p.proc.poll() is not None  # every process it started is gone
        with pytest.raises(ProcessLookupError):
            os.killpg(p.proc.pid, 0)


@pytest.mark.slow
def test_an_agent_whose_vehicle_goes_silent_stops_commanding_and_says_so(tmp_path):
    with served(tmp_path, plant="kinematic", deadline_s=0.2) as (world, base):
        exchange = free_base_port()
        agent = subprocess.Popen([str(Path(sys.executable).parent / "formation"), "agent", str(ARROW), "--vehicle", "1",
                                  "--mavlink", f"udpin:127.0.0.1:{base}", "--exchange-port", str(exchange),
                                  "--telemetry-timeout", "1.5"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})

        def flown_5_s():
            if agent.poll() is not None:
                raise AssertionError(f"the agent exited early with {agent.returncode}: {agent.stdout.read()}")
            return world.time_s >= 5.0

        try:
            wait_until(flown_5_s, 60.0, interval_s=0.05, what="5 s of flight with the agent commanding")
        except AssertionError:
            agent.kill()
            agent.communicate()
            raise
        world.stop_serving()  # the vehicle falls silent
        out, _ = agent.communicate(timeout=30)
    assert agent.returncode == 3, out
    assert "no telemetry from the vehicle for 1.5 s: stopped commanding" in out
    assert world.stats.control_steps >= 10
