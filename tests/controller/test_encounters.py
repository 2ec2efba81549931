"""The pair order both UAVs agree on, and the closest point of approach behind the look-ahead."""

import math

import numpy as np
import pytest

from controller.encounters import EncounterRules, PairOrders, at_stamp, closest_approach, in_conflict
from controller.neighbours import NeighbourPrediction
from controller.priority import has_priority_over, priority_key

TS = 0.5
LAG = 3
RULES = EncounterRules(encounter_radius_m=1200.0, conflict_miss_m=400.0, lookahead_s=20.0)


def prediction(vid, stamp, north, east, v_n=150.0, v_e=0.0, error=10.0, avoiding=False):
    points = [(north + k * TS * v_n, east + k * TS * v_e) for k in range(6)]
    return NeighbourPrediction(vid, stamp, TS, np.array(points), error, avoiding)


# ------------------------------------------------------------------ closest approach
def test_closest_approach_head_on_meets_at_the_half_way_time():
    t, miss = closest_approach(np.array([3000.0, 0.0]), np.array([-300.0, 0.0]), 20.0)
    assert t == pytest.approx(10.0) and miss == pytest.approx(0.0, abs=1e-9)


def test_closest_approach_of_a_crossing_and_an_offset_pass():
    # own at the origin flying north at 150 m/s; the other 1 km north and 1 km west, flying east at 150 m/s
    t, miss = closest_approach(np.array([1000.0, -1000.0]), np.array([-150.0, 150.0]), 20.0)
    assert t == pytest.approx(1000.0 / 150.0) and miss == pytest.approx(0.0, abs=1e-9)
    t, miss = closest_approach(np.array([3000.0, 250.0]), np.array([-300.0, 0.0]), 20.0)
    assert t == pytest.approx(10.0) and miss == pytest.approx(250.0)


def test_closest_approach_parallel_or_separating_is_now():
    assert closest_approach(np.array([0.0, 500.0]), np.array([0.0, 0.0]), 20.0) == (0.0, 500.0)
    t, miss = closest_approach(np.array([1000.0, 0.0]), np.array([100.0, 0.0]), 20.0)
    assert t == 0.0 and miss == pytest.approx(1000.0)


def test_closest_approach_beyond_the_look_ahead_is_clipped():
    t, miss = closest_approach(np.array([9000.0, 0.0]), np.array([-300.0, 0.0]), 20.0)
    assert t == 20.0 and miss == pytest.approx(3000.0)


def test_closest_approach_rounds_every_product_and_sum_on_its_own():
    """The same bits on every machine: no fused multiply-add, whichever BLAS kernel numpy picked for the CPU (both
    sides of a pair compare these numbers). On an FMA machine ``a @ b`` differs in about a quarter of these."""
    rng = np.random.default_rng(5)
    for rel, vel in zip(rng.normal(size=(2000, 2)) * 3000.0, rng.normal(size=(2000, 2)) * 300.0):
        (rn, re), (vn, ve) = rel.tolist(), vel.tolist()
        w2 = vn * vn + ve * ve
        t = min(max(-(rn * vn + re * ve) / w2, 0.0), 20.0)
        assert closest_approach(rel, vel, 20.0) == (t, math.hypot(rn + t * vn, re + t * ve))


def test_conflict_begins_on_the_look_ahead_and_lasts_until_the_pair_has_passed():
    own = prediction(0, 0.0, 0.0, 0.0, v_n=150.0)
    head_on = prediction(1, 0.0, 5000.0, 30.0, v_n=-150.0)  # 16.7 s to a 30 m miss
    parallel = prediction(1, 0.0, 0.0, 1500.0, v_n=150.0)
    assert in_conflict(own, head_on, RULES) and in_conflict(head_on, own, RULES)
    assert not in_conflict(own, parallel, RULES)
    opened = prediction(1, 0.0, 5000.0, 600.0, v_n=-150.0)  # the yielder's turn opened the miss to 600 m
    assert not in_conflict(own, opened, RULES) and in_conflict(own, opened, RULES, ongoing=True)
    passed = prediction(1, 0.0, -1500.0, 600.0, v_n=-150.0)
    assert not in_conflict(own, passed, RULES, ongoing=True)


def test_at_stamp_takes_the_newest_at_or_before():
    history = [prediction(1, s, 0.0, 0.0) for s in (1.0, 1.5, 2.5)]
    assert at_stamp(history, 2.0).stamp_s == 1.5
    assert at_stamp(history, 0.5) is None
    assert at_stamp([], 1.0) is None


# ------------------------------------------------------------------ agreement
def _fly_pair(rng, steps=80, max_delay=LAG - 1, rule="safe"):
    """Two vehicles' decisions step by step, each from what it has heard; yields (k, a yields, b yields)."""
    first = int(rng.integers(0, 5))
    ids = (first, first + 1 + int(rng.integers(0, 5)))
    errors = rng.uniform(0, 3000, size=(steps, 2)) + np.cumsum(rng.normal(0, 300, size=(steps, 2)), axis=0) ** 2 / 3000
    near = rng.random(steps) < 0.5  # the pair jumps in and out of conflict
    sent = {v: [] for v in ids}  # what each vehicle has sent: (arrival step at the other, prediction)
    orders = {v: PairOrders(v, RULES) for v in ids}
    for k in range(steps):
        decisions = {}
        for side, v in enumerate(ids):
            other = ids[1 - side]
            heard = sorted((p for arrive, p in sent[other] if arrive <= k), key=lambda p: p.stamp_s)
            own = {p.stamp_s: p for _, p in sent[v]}
            if heard:
                if rule == "safe":
                    decisions[v] = orders[v].yields_at(k * TS - LAG * TS, own, heard)
                else:  # the paper's: own error now against the neighbour's newest
                    newest = heard[-1]
                    decisions[v] = not has_priority_over(priority_key(v, errors[k, side], False),
                                                         priority_key(other, newest.distance_error_m, False))
        for side, v in enumerate(ids):
            north = 0.0 if side == 0 else (800.0 if near[k] else 6000.0)
            p = prediction(v, k * TS, north, 0.0, v_n=150.0 if side == 0 else -150.0,
                           error=float(errors[k, side]), avoiding=bool(rng.random() < 0.05))
            sent[v].append((k + 1 + int(rng.integers(0, max_delay + 1)), p))
        if len(decisions) == 2 and None not in decisions.values():
            yield k, decisions[ids[0]], decisions[ids[1]]


@pytest.mark.parametrize("seed", range(40))
def test_exactly_one_of_a_pair_yields_for_random_delays_and_errors(seed):
    rng = np.random.default_rng(seed)
    decided = list(_fly_pair(rng))
    assert len(decided) >= 80 - LAG  # decided from step LAG on
    for k, a_yields, b_yields in decided:
        assert a_yields != b_yields, f"step {k}: both {'yield' if a_yields else 'keep their course'}"


def test_the_papers_rule_lets_both_keep_their_course():
    """The cause of the measured collisions: compared against delayed errors, both sides claim priority."""
    both_claim = 0
    for seed in range(10):
        both_claim += sum(not a and not b for _, a, b in _fly_pair(np.random.default_rng(seed), rule="paper"))
    assert both_claim > 0


def test_the_order_holds_through_an_encounter_while_the_errors_cross():
    orders = {0: PairOrders(0, RULES), 1: PairOrders(1, RULES)}
    yielded = {0: [], 1: []}
    for k in range(26):  # until they are 750 m past each other
        e0, e1 = 100.0 + 10 * k, 400.0 - 10 * k  # they cross at k = 15
        gap = 3000.0 - 150.0 * k  # closing head-on, 30 m lateral offset
        p0 = prediction(0, k * TS, 0.0, 0.0, v_n=150.0, error=e0)
        p1 = prediction(1, k * TS, gap, 30.0, v_n=-150.0, error=e1)
        yielded[0].append(orders[0].yields_to(p0, p1))
        yielded[1].append(orders[1].yields_to(p1, p0))
    assert yielded[0] == [False] * 26 and yielded[1] == [True] * 26  # decided at k = 0 (1 had the larger error)


def test_an_obstacle_avoider_takes_priority_in_an_encounter_and_keeps_it_to_its_end():
    order = PairOrders(0, RULES)
    assert not order.yields_to(prediction(0, 0.0, 0, 0, error=10.0), prediction(1, 0.0, 500, 0, error=20.0))
    assert order.yields_to(prediction(0, 0.5, 0, 0, error=10.0), prediction(1, 0.5, 500, 0, error=20.0, avoiding=True))
    # the avoidance is over, the pair still 500 m apart: the order stays (no hand-back mid-encounter)
    assert order.yields_to(prediction(0, 1.0, 0, 0, error=10.0), prediction(1, 1.0, 500, 0, error=20.0))
    # once they are apart (and not closing) the errors decide again
    assert not order.yields_to(prediction(0, 1.5, 0, 0, error=10.0), prediction(1, 1.5, 3000, 0, error=20.0))


def test_a_vehicle_refuses_to_order_itself():
    with pytest.raises(ValueError, match="own prediction"):
        PairOrders(0, RULES).yields_to(prediction(1, 0.0, 0, 0), prediction(2, 0.0, 0, 0))


def test_the_pair_test_gives_the_same_bits_on_both_sides():
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = prediction(0, 0.0, *rng.uniform(-5e3, 5e3, 2), *rng.uniform(-200, 200, 2))
        b = prediction(1, 0.0, *rng.uniform(-5e3, 5e3, 2), *rng.uniform(-200, 200, 2))
        assert in_conflict(a, b, RULES) == in_conflict(b, a, RULES)
        assert in_conflict(a, b, RULES, ongoing=True) == in_conflict(b, a, RULES, ongoing=True)
