"""Delayed neighbour information: the delay line, alignment by time stamp, eq. (3.8)."""

import numpy as np
import pytest

from controller.neighbours import NeighbourPrediction, NeighbourTable, aligned_many, aligned_positions, distances_to
from formation.run.exchange import DelayedExchange


def message(stamp_s, positions, vid=1):
    return NeighbourPrediction(vid, stamp_s, 0.5, np.array(positions, dtype=float), 10.0, False)


def test_alignment_reads_the_covered_part_and_extends_linearly():
    # predicted at t = 1.0 for t = 1.0 .. 3.5 (N = 5): positions on a parabola
    pts = [(s * s, 10.0 * s) for s in range(6)]
    msg = message(1.0, pts)
    now = aligned_positions(msg, 1.0, 5)
    np.testing.assert_allclose(now, pts)
    late = aligned_positions(msg, 2.0, 5)  # two steps late: d_k = 2
    expected = [pts[2], pts[3], pts[4], pts[5]]
    # (3.8): p(n) = 2 p(n-1) - p(n-2) for the two missing steps
    p6 = (2 * 25 - 16, 2 * 50 - 40)
    p7 = (2 * p6[0] - 25, 2 * p6[1] - 50)
    np.testing.assert_allclose(late, expected + [p6, p7])


def test_prediction_from_the_future_is_refused():
    with pytest.raises(ValueError, match="future"):
        aligned_positions(message(3.0, [(0, 0)] * 6), 2.0, 5)


def test_table_keeps_each_stamp_once_in_order_and_drops_stale():
    table = NeighbourTable(own_id=0, timeout_s=1.5)
    assert table.receive(message(1.0, [(0, 0)] * 6))
    assert table.receive(message(0.5, [(0, 0)] * 6))  # late and older: kept, for the common-stamp priority
    assert not table.receive(message(1.0, [(0, 0)] * 6))  # a stamp already held
    assert not table.receive(message(2.0, [(0, 0)] * 6, vid=0))  # our own
    assert [m.stamp_s for m in table.fresh(0.9)] == [0.5]  # 1.0 is in the future at 0.9 s
    assert [m.stamp_s for m in table.fresh(2.2)] == [1.0]  # 0.5 is 1.7 s old > 1.5 s timeout
    assert table.fresh(3.0) == []  # 2 s old


def test_exchange_delays_by_one_step_plus_seeded_d_k():
    ids = (0, 1, 2)
    ex = DelayedExchange(ids, max_delay_steps=2, seed=4)
    arrivals = {}
    for k in range(50):
        ex.publish(k, 0, ("from0", k))
        for receiver in (1, 2):
            for _, sent in ex.deliver(k, receiver):
                arrivals.setdefault(receiver, []).append(k - sent)
    delays = arrivals[1] + arrivals[2]
    assert min(delays) == 1 and max(delays) == 3  # one step minimum, plus d_k in [0, 2]
    assert set(delays) == {1, 2, 3}
    # same seed, same delays; another seed, other delays
    again = DelayedExchange(ids, 2, seed=4)
    other = DelayedExchange(ids, 2, seed=5)
    for k in range(50):
        again.publish(k, 0, k)
        other.publish(k, 0, k)
    assert again.delays == ex.delays and other.delays != ex.delays


def test_zero_max_delay_means_next_step():
    ex = DelayedExchange((0, 1), max_delay_steps=0, seed=1)
    ex.publish(3, 0, "m")
    assert ex.deliver(3, 1) == [] and ex.deliver(4, 1) == ["m"]


def test_from_flat_is_the_constructor_on_flat_points():
    import dataclasses
    flat = [1.5, -2.1, 3.3, 4.0, 5.0, 6.5]  # not all float32 values: the wire rounds them
    made = NeighbourPrediction(3, 2.5, 0.5, np.array(flat).reshape(3, 2), 12.34, True)
    fast = NeighbourPrediction.from_flat(3, 2.5, 0.5, flat, 12.34, True)
    bad = np.full((3, 2), np.nan)
    rows = NeighbourPrediction.many([3, 4], [2.5, 3.0], [0.5, 0.5], np.stack([np.reshape(flat, (3, 2)), bad]),
                                    [12.34, 1.0], [True, False])
    assert rows[1] is None
    for other in (fast, rows[0]):
        assert other.wire_start == made.wire_start  # (many computes it at once, the others on first use)
        for f in dataclasses.fields(NeighbourPrediction):  # every field, those the constructor derives too
            a, b = getattr(made, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray):
                assert a.dtype == b.dtype and a.shape == b.shape and not b.flags.writeable
                np.testing.assert_array_equal(a, b)
            else:
                assert a == b and type(a) is type(b), f.name


@pytest.mark.parametrize("flat, error, ts, match", [
    ([0.0, 0.0, 1.0], 1.0, 0.5, "shape"),
    ([0.0, 0.0], 1.0, 0.5, "shape"),
    ([0.0, float("nan"), 1.0, 1.0], 1.0, 0.5, "non-finite"),
    ([0.0, 0.0, 1.0, float("inf")], 1.0, 0.5, "non-finite"),
    ([0.0, 0.0, 1.0, 1.0], -1.0, 0.5, "distance_error_m"),
    ([0.0, 0.0, 1.0, 1.0], 1.0, 0.0, "sample_time_s"),
])
def test_from_flat_refuses_what_the_constructor_refuses(flat, error, ts, match):
    with pytest.raises(ValueError, match=match):
        NeighbourPrediction.from_flat(1, 1.0, ts, flat, error, False)
    if len(flat) % 2 == 0:
        with pytest.raises(ValueError, match=match):
            NeighbourPrediction(1, 1.0, ts, np.array(flat).reshape(-1, 2), error, False)


def _fresh(predictions):
    """New predictions of the same values: nothing aligned yet (each keeps its alignments)."""
    return [NeighbourPrediction(p.vehicle_id, p.stamp_s, p.sample_time_s, p.positions_ne.copy(), p.distance_error_m,
                                p.avoiding_obstacle) for p in predictions]


def _one_by_one(predictions, t):
    return [aligned_positions(p, t, 5) for p in _fresh(predictions)]


def test_aligned_at_once_is_aligned_one_by_one():
    rng = np.random.default_rng(5)
    predictions = [message(0.5 * int(rng.integers(0, 9)), rng.normal(size=(6, 2)) * 1000.0, vid) for vid in range(30)]
    t = 4.5
    at_once = aligned_many(predictions, t, 5)
    assert at_once.shape == (30, 6, 2)
    for rows, alone in zip(at_once, _one_by_one(predictions, t)):
        assert np.array_equal(rows, alone)  # bit for bit, ages 0 to 9 (extended by 3.8)
    assert aligned_many([], t, 5).shape == (0, 6, 2)
    mixed = predictions[:2] + [message(4.0, rng.normal(size=(3, 2)), 40)]  # another point count: one by one
    assert all(np.array_equal(a, b) for a, b in zip(aligned_many(_fresh(mixed), t, 5), _one_by_one(mixed, t)))
    mixed = predictions[:9] + [message(4.0, rng.normal(size=(3, 2)), 40)]  # many, another point count: one by one
    assert all(np.array_equal(a, b) for a, b in zip(aligned_many(_fresh(mixed), t, 5), _one_by_one(mixed, t)))
    for aligned_before in (range(0, 30, 2), range(25)):  # 15 and 5 left to align: at once and one by one
        partly = _fresh(predictions)
        for i in aligned_before:
            aligned_positions(partly[i], t, 5)
        assert np.array_equal(aligned_many(partly, t, 5), at_once)
        assert all(p._aligned for p in partly)  # each keeps its alignment for the next receiver
    assert not aligned_many(predictions, t, 5).flags.writeable
    for count in (1, 4, 12):  # of one age, none aligned: together (ages 0 to 11: inside the message and beyond it)
        for age in range(12):
            alike = [message(0.0, rng.normal(size=(6, 2)) * 1000.0, vid) for vid in range(count)]
            together = aligned_many(alike, 0.5 * age, 5)
            assert together.shape == (count, 6, 2) and not together.flags.writeable
            assert all(np.array_equal(a, b) for a, b in zip(together, _one_by_one(alike, 0.5 * age)))
            assert all(not p._aligned[(age, 5)].flags.writeable for p in alike)  # kept for the next receiver
            assert np.array_equal(aligned_many(alike, 0.5 * age, 5), together)
    for few_or_many in (1, 12):  # one by one, and at once
        with pytest.raises(ValueError, match="future"):
            aligned_many(predictions[:few_or_many - 1] + [message(5.0, [(0, 0)] * 6, 50)], t, 5)


def test_distances_are_hypot_of_the_offsets():
    """Exact on Pythagorean triples; within an ulp of numpy's hypot elsewhere (few points and many)."""
    assert distances_to(0.0, 0.0, [(3.0, 4.0), (-5.0, 12.0), (0.0, -7.5)]) == [5.0, 13.0, 7.5]
    assert distances_to(100.0, -50.0, [(103.0, -46.0), (94.0, -58.0)]) == [5.0, 10.0]
    points = np.random.default_rng(6).normal(size=(400, 2)) * 3000.0
    for count in (3, 400):
        got = np.array(distances_to(12.5, -7.25, [tuple(p) for p in points[:count].tolist()]))
        want = np.hypot(12.5 - points[:count, 0], -7.25 - points[:count, 1])
        assert np.all(np.abs(got - want) <= np.spacing(want))


def test_the_predictions_by_vehicle_are_grouped_filtered_and_in_stamp_order():
    """``controller.avoidance._by_vehicle`` against a plain sort, in the table's order and in any other: by id, each
    id's stamps ascending (of a stamp given twice, the last), without the own id, other sample times or stamps
    after t."""
    import random

    from controller.avoidance import _by_vehicle

    rng = random.Random(3)
    for trial in range(500):
        predictions = [message(0.5 * rng.randint(0, 12), [(0.0, 0.0)] * 6, rng.randint(0, 6)) for _ in range(rng.randint(0, 30))]
        if rng.random() < 0.3:
            predictions.append(NeighbourPrediction(1, 1.0, 0.25, np.zeros((6, 2)), 1.0, False))  # another sample time
        if rng.random() < 0.5:  # the table's order
            predictions.sort(key=lambda p: (p.vehicle_id, p.stamp_s))
        want: dict = {}
        for p in predictions:
            if p.vehicle_id != 2 and p.stamp_s <= 4.0 and p.sample_time_s == 0.5:
                want.setdefault(p.vehicle_id, {})[p.stamp_s] = p
        want = {vid: [by[s] for s in sorted(by)] for vid, by in sorted(want.items())}
        got = _by_vehicle(predictions, 2, 0.5, 4.0)
        assert list(got) == list(want) and all(list(map(id, got[v])) == list(map(id, want[v])) for v in want), trial
