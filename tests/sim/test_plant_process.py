"""Aircraft flown in a child process give the numbers flying them here gives, and its failures are told."""

import math
from dataclasses import replace
from functools import partial

import numpy as np
import pytest

from mission.geodetic import GeodeticOrigin
from sim.airframes import get_airframe
from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams
from sim.plant_process import PlantProcess, PlantProcessError

ORIGIN = GeodeticOrigin(-35.363261, 149.165230, 584.0)


def _jets():
    params = JsbsimPlantParams(get_airframe("A4"), ORIGIN, 3000.0)
    return [JsbsimAircraft(np.array([0.0, 400.0 * i, math.pi / 2, 150.0, 0.0]), params, turbulence_seed=i + 1)
            for i in range(2)]


def _gliders():
    return [KinematicAircraft(np.array([0.0, 300.0 * i, 0.3 * i, 150.0, 0.0]), KinematicPlantParams()) for i in range(3)]


@pytest.mark.jsbsim
@pytest.mark.parametrize("frames", [1, 10])
def test_jsbsim_aircraft_flown_in_the_child_give_the_local_numbers_bit_for_bit(frames):
    local = _jets()
    commands = [np.array([150.0 + 5 * k, math.radians(20.0) * (-1) ** k]) for k in range(4)]
    with PlantProcess(_jets) as plants:
        remote = plants.aircraft
        assert [a.kind for a in remote] == ["jsbsim", "jsbsim"]
        assert all(np.array_equal(r.state, a.state) and r.snapshot() == a.snapshot() for r, a in zip(remote, local))
        for command in commands:
            for i, a in enumerate(local):
                plants.begin(i, command + i, 0.5, frames)  # both fly before either is read
            for i, a in enumerate(local):
                pieces, snapshots = [], []
                for f in range(frames):
                    path = a.advance_positions(command + i, 0.5 / frames if frames > 1 else 0.5)
                    pieces.append(path if f == 0 else path[1:])
                    snapshots.append(a.snapshot())
                flown = remote[i].flown()
                assert np.array_equal(flown.positions_ne, np.concatenate(pieces, axis=0))
                assert flown.snapshots == tuple(snapshots)
                assert np.array_equal(remote[i].state, a.state) and remote[i].altitude_m == a.altitude_m
        assert flown.positions_ne.shape == (61, 2)  # 120 Hz for 0.5 s, and the start


def test_each_aircraft_reads_its_own_answer_whatever_order_it_is_read_in():
    local = _gliders()
    with PlantProcess(_gliders) as plants:
        for k in range(3):
            for i in range(3):
                plants.begin(i, np.array([140.0 + 10 * i, 0.2 * (k - 1)]), 0.5, frames=5)
            for i in (2, 0, 1):  # not the order begun
                a = local[i]
                expected = np.concatenate([a.advance_positions(np.array([140.0 + 10 * i, 0.2 * (k - 1)]), 0.1)[f > 0:]
                                           for f in range(5)], axis=0)
                assert np.array_equal(plants.aircraft[i].flown().positions_ne, expected)
                assert np.array_equal(plants.aircraft[i].state, a.state)


def test_a_step_begun_twice_without_reading_keeps_both_in_order():
    local = _gliders()[0]
    with PlantProcess(partial(lambda: _gliders()[:1])) as plants:
        plants.begin(0, np.array([160.0, 0.3]), 0.5)
        plants.begin(0, np.array([170.0, -0.3]), 0.5)  # the first answer is taken in before this one is sent
        local.advance_positions(np.array([160.0, 0.3]), 0.5)
        last = local.advance_positions(np.array([170.0, -0.3]), 0.5)
        assert np.array_equal(plants.aircraft[0].flown().positions_ne, last)
        assert np.array_equal(plants.aircraft[0].state, local.state)


def test_more_steps_begun_than_the_pipe_holds_are_answered_in_order():
    many = 80  # 80 answers of 0.5 s at 100 Hz would not fit the pipe at once
    build = partial(lambda: [KinematicAircraft(np.array([0.0, 50.0 * i, 0.0, 150.0, 0.0]), KinematicPlantParams())
                             for i in range(many)])
    local = build()
    with PlantProcess(build) as plants:
        for i in range(many):
            plants.begin(i, np.array([150.0, 0.01 * i]), 0.5)
        for i in (many - 1, 0, many // 2):
            assert np.array_equal(plants.aircraft[i].flown().positions_ne,
                                  local[i].advance_positions(np.array([150.0, 0.01 * i]), 0.5))


def test_a_child_that_died_is_told_when_a_step_is_begun():
    plants = PlantProcess(_gliders)
    plants._process.kill()
    plants._process.join()
    with pytest.raises(PlantProcessError, match="died"):
        for _ in range(3):  # the first request may still fit the pipe: the answer never comes
            plants.begin(0, np.array([150.0, 0.0]), 0.5)
            plants.aircraft[0].state
    plants.close()


def _failing_build():
    raise RuntimeError("no such airframe here")


def test_a_child_that_fails_to_build_says_why():
    with pytest.raises(PlantProcessError, match="no such airframe here"):
        PlantProcess(_failing_build).aircraft  # read once the child has tried: the build runs there


class _Brittle(KinematicAircraft):
    """A plant that refuses to fly."""

    def advance_positions(self, command, duration_s):
        raise ValueError(f"refused to fly {command}")


def test_a_failure_in_flight_is_raised_where_the_answer_is_read():
    with PlantProcess(lambda: [_Brittle(np.array([0.0, 0.0, 0.0, 150.0, 0.0]), KinematicPlantParams())]) as plants:
        plants.begin(0, np.array([150.0, 0.0]), 0.5)
        with pytest.raises(PlantProcessError, match="refused to fly"):
            plants.aircraft[0].state
    with pytest.raises(ValueError, match="frames"):
        PlantProcess(_gliders).begin(0, np.array([150.0, 0.0]), 0.5, frames=0)


def test_the_child_stops_when_closed_and_when_the_parent_end_closes():
    plants = PlantProcess(_gliders)
    plants.close()
    assert not plants._process.is_alive()
    orphan = PlantProcess(_gliders)
    orphan._connection.close()  # as when the parent dies: the child's recv ends
    orphan._process.join(timeout=5.0)
    assert not orphan._process.is_alive()


@pytest.mark.jsbsim
@pytest.mark.slow
def test_a_run_with_its_jsbsim_aircraft_in_a_child_process_is_the_same_run():
    from formation.run.inprocess import fly_inprocess
    from formation.run.weather import GPS_5HZ
    from formation.scenario import load_scenario
    scenario = load_scenario("paper_arrow").with_overrides(plant="jsbsim", wind=(10.0, 270.0))
    scenario = replace(scenario, duration_s=20.0, sensors=GPS_5HZ,  # frames of 50 ms with sensing between them
                       nmpc=replace(scenario.nmpc, sample_time_s=0.2))  # a sample time not exact in binary
    here, there = fly_inprocess(scenario), fly_inprocess(scenario, plant_process=True)
    for name in ("state", "command", "desired_ne", "solver_ok", "priority"):
        assert np.array_equal(getattr(here.record, name), getattr(there.record, name)), name
    assert {k: v for k, v in here.metrics.items() if k not in ("wall_time_s", "solver")} == \
        {k: v for k, v in there.metrics.items() if k not in ("wall_time_s", "solver")}
    assert here.metrics["solver"]["status_counts"] == there.metrics["solver"]["status_counts"]


def test_a_plant_process_is_worthwhile_only_with_fork_and_a_core_to_spare(monkeypatch):
    import os
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    assert PlantProcess.worthwhile()
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    assert not PlantProcess.worthwhile()
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr("multiprocessing.get_all_start_methods", lambda: ["spawn"])
    assert not PlantProcess.worthwhile()
