"""The NMPC's contracts: Table 1 as hard constraints, honest failures, penalties, convergence."""

import math

import numpy as np
import pytest

from controller.neighbours import NeighbourPrediction
from controller.nmpc import FormationNmpc
from controller.settings import NmpcSettings
from controller.vehicle_mission import VehicleMission
from mission.geometry import SlotOffset
from mission.obstacles import Obstacle
from mission.reference import ReferenceTrajectory, TurnSegment
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams

TOL = 1e-9


def demanding_mission(obstacles=()):
    # the reference turns hard both ways while the UAV starts far off its slot, backwards
    turns = (TurnSegment(0.0, 15.0, 0.035), TurnSegment(15.0, 30.0, -0.035))
    ref = ReferenceTrajectory(0.0, 0.0, 0.0, 150.0, turns, 0.035)
    return VehicleMission(0, SlotOffset(250.0, 144.0), ref, tuple(obstacles))


def fly(nmpc, x0, steps, neighbours=lambda t, x: ()):
    plane = KinematicAircraft(x0, KinematicPlantParams())
    out = []
    for k in range(steps):
        t = k * nmpc.settings.sample_time_s
        r = nmpc.step(t, plane.state.copy(), neighbours(t, plane.state))
        out.append(r)
        plane.advance(r.command, nmpc.settings.sample_time_s)
    return out, plane


@pytest.mark.parametrize("solver", ["sqpmethod", "ipopt"])
def test_commands_respect_bounds_and_rate_limits(solver):
    settings = NmpcSettings(solver=solver, max_neighbours=0)
    nmpc = FormationNmpc(settings, demanding_mission())
    x0 = np.array([-3000.0, 2000.0, math.pi, 195.0, -0.4])  # flying away from the slot
    results, _ = fly(nmpc, x0, 60)
    cmds = np.array([r.command for r in results])
    lim = settings.limits
    assert cmds[:, 0].min() >= lim.speed_min_m_s - TOL and cmds[:, 0].max() <= lim.speed_max_m_s + TOL
    assert np.abs(cmds[:, 1]).max() <= lim.roll_max_rad + TOL
    first = np.array([195.0, -0.4])
    steps = np.abs(np.diff(np.vstack([first, cmds]), axis=0))
    assert steps[:, 0].max() <= 10.0 + TOL  # 20 m/s^2 * 0.5 s
    assert steps[:, 1].max() <= math.radians(10.0) + TOL  # 20 deg/s * 0.5 s
    # the demand is real: the limits are reached
    assert np.isclose(np.abs(cmds[:, 1]).max(), lim.roll_max_rad) or np.isclose(steps[:, 1].max(), math.radians(10))
    for r in results:  # every plan, not only the applied command, is feasible
        assert np.all(np.abs(np.diff(r.planned_commands[:, 1])) <= math.radians(10.0) + TOL)


def test_closed_loop_converges_to_the_slot():
    ref = ReferenceTrajectory(0.0, 0.0, math.pi / 2, 150.0)
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0), VehicleMission(0, SlotOffset(-250.0, 144.0), ref))
    results, plane = fly(nmpc, np.array([-800.0, -1500.0, 1.2, 150.0, 0.0]), 160)  # 80 s
    errors = [r.distance_error_m for r in results]
    assert errors[0] > 1500
    assert max(errors[-20:]) < 5.0
    assert plane.state[3] == pytest.approx(150.0, abs=0.5)
    assert math.cos(plane.state[2] - math.pi / 2) > 0.999


def test_failed_solve_is_reported_and_falls_back_to_shifted_plan(monkeypatch):
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0), demanding_mission())
    x = np.array([-500.0, 0.0, 0.0, 150.0, 0.0])
    first = nmpc.step(0.0, x)
    assert first.ok
    real_solver = nmpc._solver

    class Failing:
        wall_s = 1e-4

        def __call__(self, *args):  # as the real one, told to raise on failure (``NmpcSettings.solver_stats``)
            self.outputs = real_solver(*args)
            raise RuntimeError("nlpsol process failed (injected)")

        def stats(self):
            return {"success": False, "return_status": "Injected_Failure", "iter_count": 0, "t_wall_total": 1e-4}

    monkeypatch.setattr(nmpc, "_solver", Failing())
    second = nmpc.step(0.5, x)
    assert not second.ok and second.status == "Injected_Failure"
    assert nmpc.failures == 1 and nmpc.solves == 2
    np.testing.assert_allclose(second.command, first.planned_commands[1], atol=1e-9)


def test_obstacle_ahead_switches_penalty_and_turns_away():
    ref = ReferenceTrajectory(0.0, 0.0, 0.0, 150.0)  # slot flies north, straight through the obstacle
    obstacle = Obstacle(3000.0, 50.0, 400.0)
    mission = VehicleMission(0, SlotOffset(0.0, 0.0), ref, (obstacle,))
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0), mission)
    results, plane = fly(nmpc, np.array([0.0, 0.0, 0.0, 150.0, 0.0]), 60)
    assert any(r.avoiding_obstacle for r in results[:10])
    states = np.array([r.predicted_states[0] for r in results])
    clearance = np.hypot(states[:, 0] - obstacle.north_m, states[:, 1] - obstacle.east_m) - obstacle.radius_m
    assert clearance.min() > 100.0 - 1.0  # l_M kept (within a metre)


def test_lower_priority_uav_yields_and_higher_priority_does_not():
    ref = ReferenceTrajectory(0.0, 0.0, 0.0, 150.0)
    mission = VehicleMission(0, SlotOffset(0.0, 0.0), ref)
    settings = NmpcSettings(max_neighbours=1, penalty="smooth")  # the paper's rule: decided at once

    def neighbour(error_m):
        def heard(t, x):  # stamped one step ago: a neighbour 100 m ahead now, at 150 m/s
            pts = np.array([[x[0] + 25.0 + 75.0 * s, x[1]] for s in range(6)])
            return [NeighbourPrediction(1, t - 0.5, 0.5, pts, error_m, False)]
        return heard

    low = FormationNmpc(settings, mission)
    r_low = low.step(0.0, np.array([-300.0, 0.0, 0.0, 150.0, 0.0]), neighbour(0.0)(0.0, np.array([-300.0, 0.0])))
    assert r_low.avoiding_collision and r_low.yielding_to == (1,)
    high = FormationNmpc(settings, mission)
    r_high = high.step(0.0, np.array([-300.0, 0.0, 0.0, 150.0, 0.0]), neighbour(900.0)(0.0, np.array([-300.0, 0.0])))
    assert not r_high.avoiding_collision and r_high.yielding_to == ()
    # the yielding one slows down more than the one that keeps its course
    assert r_low.planned_commands[:, 0].mean() < r_high.planned_commands[:, 0].mean()


def test_safe_mode_decides_at_the_common_stamp_and_yields_until_then():
    """Safe mode: undecided (it yields) for the first lag steps, then the errors at stamp t - lag Ts decide."""
    ref = ReferenceTrajectory(0.0, 0.0, 0.0, 150.0)
    mission = VehicleMission(0, SlotOffset(0.0, 0.0), ref)
    settings = NmpcSettings(max_neighbours=1)
    assert settings.penalty == "safe"
    for their_error, yields_later in ((0.0, True), (900.0, False)):
        nmpc = FormationNmpc(settings, mission)
        x = np.array([-300.0, 0.0, 0.0, 150.0, 0.0])
        heard, yielded = [], []
        for k in range(6):
            t = 0.5 * k
            result = nmpc.step(t, x, heard)
            yielded.append(1 in result.yielding_to)
            # the neighbour flies 400 m ahead on the same line, its prediction heard one step later
            pts = np.array([[x[0] + 400.0 + 75.0 * s, x[1]] for s in range(6)])
            heard.append(NeighbourPrediction(1, t, 0.5, pts, their_error, False))
            x = result.predicted_states[1]
        assert not yielded[0]  # nothing heard yet
        assert yielded[1:settings.priority_lag_steps] == [True] * (settings.priority_lag_steps - 1)
        assert yielded[settings.priority_lag_steps:] == [yields_later] * (6 - settings.priority_lag_steps)


class _StatusSolver:
    """The real solver's iterate with a status and success flag of the test's choosing."""

    def __init__(self, real, status, success=False, x=None):
        self.real, self.status, self.success, self.x = real, status, success, x

    wall_s = 1e-4

    def __call__(self, *args):  # BoundFunction's: outputs x, f, g, lam_x, lam_g, lam_p
        out = list(self.real(*args))
        if self.x is not None:
            out[0] = np.asarray(self.x(out[0]), dtype=float)
        self.outputs = out
        if not self.success:  # as sqpmethod, told to raise on failure (``NmpcSettings.solver_stats``)
            raise RuntimeError("nlpsol process failed (injected)")
        return out

    def stats(self):
        return {"success": self.success, "return_status": self.status, "iter_count": 30, "t_wall_total": 1e-4}


def test_a_feasible_iterate_at_the_iteration_limit_is_used():
    """sqp-rti stops after one SQP iteration: unless that one converged, on its iteration limit, and it flies the iterate."""
    settings = NmpcSettings(solver="sqp-rti", max_neighbours=0)
    nmpc = FormationNmpc(settings, demanding_mission())
    results, _ = fly(nmpc, np.array([-3000.0, 2000.0, math.pi, 195.0, -0.4]), 40)
    limited = [r for r in results if r.status == "Maximum_Iterations_Exceeded"]
    assert len(limited) >= 5 and all(r.ok and r.outcome == "iterate" for r in limited)
    assert nmpc.failures == 0
    first_plan_step = limited[0].planned_commands
    assert not np.allclose(first_plan_step[0], first_plan_step[-1])  # a real plan, not the held command


def test_an_infeasible_iterate_at_the_iteration_limit_is_a_failure(monkeypatch):
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0), demanding_mission())
    x = np.array([-500.0, 0.0, 0.0, 150.0, 0.0])
    first = nmpc.step(0.0, x)
    monkeypatch.setattr(nmpc, "_solver", _StatusSolver(nmpc._solver, "Maximum_Iterations_Exceeded",
                                                       x=lambda z: np.clip(np.asarray(z) + 0.5, -1.5, 1.5)))
    second = nmpc.step(0.5, x)  # each command 0.5 scaled units (25 m/s) off: the rate limits are broken
    assert second.outcome == "failed" and not second.ok and nmpc.failures == 1
    np.testing.assert_allclose(second.command, first.planned_commands[1], atol=1e-9)


def test_failures_in_a_row_reinitialise_instead_of_freezing_the_command(monkeypatch):
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0, reinit_after_failures=3), demanding_mission())
    x = np.array([-500.0, 0.0, 0.0, 150.0, 0.0])
    nmpc.step(0.0, x)
    monkeypatch.setattr(nmpc, "_solver", _StatusSolver(nmpc._solver, "Infeasible_Problem_Detected",
                                                       x=lambda z: np.full(np.asarray(z).shape, np.nan)))
    steps = [nmpc.step(0.5 * k, x) for k in range(1, 6)]
    assert [s.failures_in_row for s in steps] == [1, 2, 3, 4, 5]
    assert [s.reinitialised for s in steps] == [False, False, True, True, True]
    # the fresh plan ramps towards the slot's own command: the roll command moves towards roll_d (0 here
    # at the start of a 0.035 rad/s turn: atan(v w / g) = 28 deg) instead of staying frozen
    roll_d = math.atan(150.0 * 0.035 / 9.80665)
    assert abs(steps[-1].command[1] - roll_d) < abs(steps[1].command[1] - roll_d)
    for a, b in zip(steps, steps[1:]):  # still within the rate limits
        assert abs(b.command[1] - a.command[1]) <= math.radians(10.0) + TOL


def _with_priority_against(points_at, steps=5):
    """The UAV with priority (its neighbour's error is far larger) flies ``steps`` steps on its slot, hearing after
    each the neighbour's prediction ``points_at(k, x)``; (the last result, the NMPC, the state, what it heard)."""
    mission = VehicleMission(0, SlotOffset(0.0, 0.0), ReferenceTrajectory(0.0, 0.0, 0.0, 150.0))
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=1), mission)
    x = np.array([0.0, 0.0, 0.0, 150.0, 0.0])
    heard = []
    for k in range(steps):
        t = 0.5 * k
        result = nmpc.step(t, x, heard)
        heard.append(NeighbourPrediction(1, t, 0.5, points_at(k, x), 5000.0, False))
        x = result.predicted_states[1]
    return result, nmpc, x, heard


def test_the_uav_with_priority_avoids_too_when_a_collision_is_seconds_away():
    """Safe mode's last resort: a CPA closer than 0.75 d_D within 6 s makes both avoid, whatever the order."""
    for gap_m, avoids in ((1500.0, True), (5000.0, False)):  # 5 s or 16.7 s to a head-on CPA at 300 m/s
        # the neighbour flies head-on at us 20 m to the side
        result, *_ = _with_priority_against(
            lambda k, x: np.array([[x[0] + gap_m - 150.0 * k * 0.5 - 75.0 * s, 20.0] for s in range(6)]))
        assert (1 in result.yielding_to) == avoids, gap_m


@pytest.mark.parametrize("miss_m, shrink_m_per_step, avoids", [(180.0, 0.0, False), (180.0, 2.0, False),
                                                                 (180.0, 30.0, True), (230.0, 30.0, False)])
def test_the_uav_with_priority_avoids_when_the_yielder_is_losing_the_miss(miss_m, shrink_m_per_step, avoids):
    """A CPA 180 m off (inside d_D, above 0.75 d_D) 4 s away: held or nearly held, the yielder is left to it;
    shrinking 30 m a step (a squeezed yielder), carried to the CPA it is under 0.75 d_D, and both avoid.
    Outside the protected zone (230 m) a shrinking miss is the yielder's own business."""
    # head-on at 300 m/s of closing, 4 s to the CPA at the last step; the miss ends at miss_m
    _, nmpc, x, heard = _with_priority_against(lambda k, x: np.array(
        [[x[0] + 1200.0 + 150.0 * (4 - k) - 75.0 * s, x[1] + miss_m + shrink_m_per_step * (4 - k)] for s in range(6)]))
    result = nmpc.step(2.5, x, heard)
    assert (1 in result.yielding_to) == avoids


def test_a_prediction_of_another_sample_time_is_left_out():
    """One fake prediction with Ts = 1e-6 s would otherwise be extended (t - stamp) / Ts steps."""
    import time

    ref = ReferenceTrajectory(0.0, 0.0, 0.0, 150.0)
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=1, penalty="smooth"), VehicleMission(0, SlotOffset(0.0, 0.0), ref))
    pts = np.array([[100.0 + s, 0.0] for s in range(6)])
    fake = NeighbourPrediction(1, 0.0, 1e-6, pts, 0.0, False)
    future = NeighbourPrediction(1, 60.0, 0.5, pts, 0.0, False)
    started = time.perf_counter()
    result = nmpc.step(49.0, np.array([0.0, 0.0, 0.0, 150.0, 0.0]), [fake, future])
    assert time.perf_counter() - started < 1.0
    assert result.ok and result.yielding_to == ()


def test_reading_the_solver_stats_changes_no_number_and_tells_the_iterations():
    x0 = np.array([-3000.0, 2000.0, math.pi, 195.0, -0.4])
    quiet, _ = fly(FormationNmpc(NmpcSettings(max_neighbours=0), demanding_mission()), x0, 30)
    read, _ = fly(FormationNmpc(NmpcSettings(max_neighbours=0, solver_stats=True), demanding_mission()), x0, 30)
    for a, b in zip(quiet, read, strict=True):
        assert np.array_equal(a.planned_commands, b.planned_commands) and (a.status, a.outcome) == (b.status, b.outcome)
        assert a.iterations == -1 if a.status == "Solve_Succeeded" else a.iterations >= 1
        assert b.iterations >= 1
    assert sum(r.status == "Solve_Succeeded" for r in quiet) >= 20


def test_a_runtime_error_other_than_the_failure_it_was_told_to_raise_is_raised(monkeypatch):
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0), demanding_mission())
    x = np.array([-500.0, 0.0, 0.0, 150.0, 0.0])
    nmpc.step(0.0, x)

    class Broken:
        wall_s = 1e-4

        def __call__(self, *args):
            raise RuntimeError("the solver's library is gone")

    monkeypatch.setattr(nmpc, "_solver", Broken())
    with pytest.raises(RuntimeError, match="library is gone"):
        nmpc.step(0.5, x)
