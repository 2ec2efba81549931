"""What makes the step fast without changing a bit: bound casadi calls, the slot-track memo, one NLP per problem."""

import math

import casadi as ca
import numpy as np
import pytest

from controller import FormationNmpc, ProblemCache
from controller.bound_function import BoundFunction
from controller.settings import NmpcSettings
from controller.slot_track_memo import SlotTrackMemo
from controller.vehicle_mission import VehicleMission
from mission.geometry import SlotOffset
from mission.reference import ReferenceTrajectory, TurnSegment


def test_a_bound_function_gives_the_plain_call_numbers_and_times_with_the_clock_given():
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    f = ca.Function("f", [x, p], [ca.vertcat(ca.sin(x[0]) * p[0], x[1] ** 2 + p[1]), ca.sumsqr(x)])
    ticks = iter(np.arange(100) * 0.25)  # each call sees two ticks: 0.25 s
    bound = BoundFunction(f, clock=lambda: float(next(ticks)))
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=2)
        out = [o.copy() for o in bound(a, b)] if _ else [o.copy() for o in BoundFunction(f)(a, b)]
        plain = f(a, b)
        assert np.array_equal(out[0], np.asarray(plain[0]).ravel()) and out[1][0] == float(plain[1])
    assert math.isnan(BoundFunction(f).wall_s)
    assert bound.wall_s == pytest.approx(0.25)
    with pytest.raises(ValueError, match="sparse"):
        BoundFunction(ca.Function("g", [x], [ca.SX(ca.Sparsity.diag(3))]))


def _turning_mission():
    ref = ReferenceTrajectory(0.0, 0.0, 0.3, 150.0, (TurnSegment(3.2, 20.0, 0.035), TurnSegment(30.0, 40.0, -0.02)), 0.035)
    return VehicleMission(0, SlotOffset(-250.0, 144.0), ref)


def test_the_memo_gives_each_step_the_rows_of_its_own_times_bit_for_bit():
    mission = _turning_mission()
    memo = SlotTrackMemo(mission, 0.5, 5, block_steps=8)
    times = [0.5 * k for k in range(100)] + [3.3, 3.3, 17.1, 0.5]  # on the grid, then off it, then back
    for t in times:
        assert np.array_equal(memo.track(t), mission.slot_track(t + 0.5 * np.arange(6)))
    with pytest.raises(ValueError):
        SlotTrackMemo(mission, 0.5, 5, block_steps=0)


def test_controllers_of_one_problem_share_it_and_fly_as_if_alone():
    settings = NmpcSettings(max_neighbours=0)
    shared = ProblemCache()
    a, b = (FormationNmpc(settings, _turning_mission(), shared) for _ in range(2))
    c = FormationNmpc(NmpcSettings(max_neighbours=1), _turning_mission(), shared)
    alone = FormationNmpc(settings, _turning_mission())
    assert len(shared._built) == 2
    x = np.array([-1200.0, 300.0, 0.0, 150.0, 0.0])
    for k in range(6):  # interleaved: each on its own solver memory
        ra, rb, ralone = a.step(0.5 * k, x), b.step(0.5 * k, x + [5.0, 0, 0, 0, 0]), alone.step(0.5 * k, x)
        c.step(0.5 * k, x)
        assert np.array_equal(ra.command, ralone.command) and not np.array_equal(ra.predicted_states, rb.predicted_states)
        x = ra.predicted_states[1]
