"""rendezvous_index and command_violations on hand-made inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.settings import CommandLimits
from formation.results.metrics import command_violations, rendezvous_index
from formation.results.record import RunRecord

TS = 0.5
LIMITS = CommandLimits()   # Table 1: 100..200 m/s, roll +-30 deg, 20 m/s^2, 20 deg/s
# over one Ts = 0.5 s: speed may change by 10 m/s, roll by 10 deg


# --------------------------------------------------------------------------- rendezvous_index


def _within(n: int, true_at) -> np.ndarray:
    w = np.zeros(n, dtype=bool)
    w[list(true_at)] = True
    return w


def test_never_within_is_none() -> None:
    assert rendezvous_index(np.zeros(40, dtype=bool), 20) is None


def test_within_from_step_5_onward() -> None:
    assert rendezvous_index(_within(40, range(5, 40)), 20) == 5


def test_within_from_the_start() -> None:
    assert rendezvous_index(np.ones(40, dtype=bool), 20) == 0


def test_dip_before_the_hold_ends_restarts_the_count() -> None:
    within = _within(40, range(5, 40))
    within[15] = False                       # 10 steps in, 10 short of the hold
    assert rendezvous_index(within, 20) == 16


def test_dip_after_the_hold_does_not_move_it() -> None:
    within = _within(40, range(5, 40))
    within[30] = False                       # steps 5..29 already held 25 >= 20
    assert rendezvous_index(within, 20) == 5


def test_first_long_enough_stretch_wins() -> None:
    # 5..14 (10 steps, too short), then 18..39 (22 steps)
    assert rendezvous_index(_within(40, list(range(5, 15)) + list(range(18, 40))), 20) == 18


def test_hold_exactly_met_at_the_end() -> None:
    assert rendezvous_index(_within(40, range(20, 40)), 20) == 20


def test_within_for_fewer_than_hold_steps_at_the_end_is_none() -> None:
    assert rendezvous_index(_within(40, range(21, 40)), 20) is None   # 19 steps
    assert rendezvous_index(_within(40, range(30, 40)), 20) is None   # 10 steps


def test_empty_is_none() -> None:
    assert rendezvous_index(np.zeros(0, dtype=bool), 20) is None


# --------------------------------------------------------------------------- command_violations


def _record(commands, initial) -> RunRecord:
    """Two steps, one vehicle; ``commands`` is [(v, roll_deg), (v, roll_deg)]."""
    cmd = np.array([[[v, math.radians(r)]] for v, r in commands], dtype=float)   # (2, 1, 2)
    k = cmd.shape[0]
    return RunRecord(
        sample_time_s=TS,
        vehicle_ids=(0,),
        time_s=np.arange(k) * TS,
        state=np.zeros((k, 1, 5)),
        command=cmd,
        initial_command=np.array([[initial[0], math.radians(initial[1])]], dtype=float),
        desired_ne=np.zeros((k, 1, 2)),
        priority=np.ones((k, 1), dtype=int),
        solve_time_ms=np.full((k, 1), 1.0),
        solver_ok=np.ones((k, 1), dtype=bool),
        obstacle_avoidance=np.zeros((k, 1), dtype=bool),
        collision_avoidance=np.zeros((k, 1), dtype=bool),
    )


@pytest.mark.parametrize("commands, initial, expected", [
    # all within bounds and rates
    ([(155.0, 5.0), (160.0, 10.0)], (150.0, 0.0), 0),
    # at the bounds and at the full rate: still good
    ([(200.0, 30.0), (190.0, 20.0)], (195.0, 25.0), 0),
    ([(100.0, -30.0), (110.0, -20.0)], (105.0, -25.0), 0),
    # speed above 200 m/s
    ([(200.0, 0.0), (201.0, 0.0)], (195.0, 0.0), 1),
    # speed below 100 m/s
    ([(99.0, 0.0), (100.0, 0.0)], (100.0, 0.0), 1),
    # roll beyond +-30 deg
    ([(150.0, 25.0), (150.0, 31.0)], (150.0, 20.0), 1),
    ([(150.0, -31.0), (150.0, -25.0)], (150.0, -25.0), 1),
    # a roll step of 11 deg between consecutive commands (max 20 deg/s * 0.5 s = 10 deg)
    ([(150.0, 0.0), (150.0, 11.0)], (150.0, 0.0), 1),
    ([(150.0, 5.0), (150.0, -6.0)], (150.0, 0.0), 1),
    # a speed step of 11 m/s (max 20 m/s^2 * 0.5 s = 10 m/s)
    ([(150.0, 0.0), (161.0, 0.0)], (150.0, 0.0), 1),
    # the first command is compared against the command in force before it
    ([(165.0, 0.0), (165.0, 0.0)], (150.0, 0.0), 1),
    ([(150.0, 11.0), (150.0, 11.0)], (150.0, 0.0), 1),
    # both commands bad
    ([(165.0, 0.0), (180.0, 0.0)], (150.0, 0.0), 2),
    # one command breaking a bound and a rate is one violation
    ([(215.0, 0.0), (205.0, 0.0)], (200.0, 0.0), 2),
], ids=["good", "good_at_upper_bounds", "good_at_lower_bounds", "speed_201", "speed_99", "roll_31",
        "roll_minus_31", "roll_step_11", "roll_step_minus_11", "speed_step_11", "first_vs_initial_speed",
        "first_vs_initial_roll", "both_bad", "bound_and_rate_count_once"])
def test_command_violations(commands, initial, expected: int) -> None:
    assert command_violations(_record(commands, initial), LIMITS, TS) == expected


def test_rate_limit_scales_with_sample_time() -> None:
    # a 15 m/s step breaks the rate at Ts = 0.5 (10 m/s) but not at Ts = 1.0 (20 m/s)
    rec = _record([(150.0, 0.0), (165.0, 0.0)], (150.0, 0.0))
    assert command_violations(rec, LIMITS, 0.5) == 1
    assert command_violations(rec, LIMITS, 1.0) == 0


@pytest.mark.parametrize("commands, expected", [
    ([(150.0, math.nan), (150.0, 0.0)], 1),
    ([(150.0, 0.0), (math.nan, 0.0)], 1),
    ([(math.nan, math.nan), (math.nan, math.nan)], 2),
    ([(150.0, 0.0), (math.inf, 0.0)], 1),
], ids=["nan_roll_first", "nan_speed_second", "all_nan", "inf_speed"])
def test_non_finite_commands_are_counted(commands, expected: int) -> None:
    assert command_violations(_record(commands, (150.0, 0.0)), LIMITS, TS) == expected


def test_vehicles_are_counted_separately() -> None:
    rec = _record([(150.0, 0.0), (150.0, 0.0)], (150.0, 0.0))
    # add a second vehicle whose second command is 201 m/s
    second = np.array([[150.0, 0.0], [201.0, 0.0]])[:, None, :]
    second[0, 0, 0] = 195.0
    rec.command = np.concatenate([rec.command, second], axis=1)
    rec.initial_command = np.array([[150.0, 0.0], [195.0, 0.0]])
    assert command_violations(rec, LIMITS, TS) == 1


# --------------------------------------------------------------------------- the solver's counts


def test_a_step_without_a_solve_is_neither_a_solve_nor_a_failure() -> None:
    """A late MAVLink agent skips a state (``missed_deadlines`` counts it) and logs no solve for that step: the
    solver block counts the steps solved, and a failure run is of failed solves."""
    from formation.results.metrics import compute_metrics
    from formation.results.truth import TruthSummary

    steps = 8
    rec = RunRecord.blank(TS, 2, steps, 0.0, initial_command=np.full((2, 2), 150.0))
    rec.command[:] = (150.0, 0.0)
    rec.solve_time_ms[:] = 0.2
    rec.solver_ok[:] = True
    rec.solver_status[:] = "Solve_Succeeded"
    skipped = [(2, 0), (3, 0), (5, 1)]  # no solve logged
    for k, v in skipped:
        rec.solve_time_ms[k, v], rec.solver_ok[k, v], rec.solver_status[k, v] = math.nan, False, ""
    for k in (1, 4, 6):  # vehicle 0's failed solves, one skipped step between the first two
        rec.solver_ok[k, 0], rec.solver_status[k, 0] = False, "Infeasible_Problem_Detected"
    truth = TruthSummary(500.0, 300.0, (300.0, 300.0), 0, 0, (2, 1))
    solver = compute_metrics(rec, truth, scenario="s", plant="kinematic", transport="mavlink", seed=1, limits=LIMITS,
                             solver_name="sqpmethod", wall_time_s=1.0)["solver"]
    assert solver["solves"] == 2 * steps - len(skipped)
    assert solver["failures"] == 3
    assert solver["max_failures_in_row"] == 2  # steps 1 and 4: the skipped 2 and 3 between them are no solves
    assert solver["status_counts"] == {"Solve_Succeeded": 2 * steps - len(skipped) - 3, "Infeasible_Problem_Detected": 3}
