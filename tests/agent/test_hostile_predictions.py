"""Predictions that could not come from a neighbour of this scenario are refused and counted (issue 12, item 3)."""

import time

import numpy as np
import pytest

from agent.neighbour_link import PLAUSIBLE_AT_ONCE_FROM, NeighbourLink
from controller.neighbours import NeighbourPrediction
from tests.bridge.bridge_harness import free_base_port
from tests.waiting import wait_until

pytestmark = pytest.mark.mavlink

TS = 0.5


def prediction(vid=0, stamp=1.0, ts=TS, points=6, scale=1.0):
    pos = np.array([[100.0 * s * scale, 0.0] for s in range(points)])
    return NeighbourPrediction(vid, stamp, ts, pos, 12.34, False)


@pytest.mark.parametrize("case, sender_id, bad", [
    ("sample time far below the scenario's", 0, prediction(ts=1e-6)),
    ("too few points for the horizon", 0, prediction(points=3)),
    ("a sender that is no vehicle of the scenario", 7, prediction(vid=7)),  # the id is the frame's system id
    ("stamped far in the future", 0, prediction(stamp=1e6)),
    ("a stamp off the sample grid", 0, prediction(stamp=1.1)),
    ("positions thousands of km away", 0, prediction(scale=1e7)),
])
def test_an_implausible_prediction_is_refused_and_counted(case, sender_id, bad):
    base = free_base_port()
    sender = NeighbourLink(0, listen_port=base, peers=[("127.0.0.1", base + 1)], seed=1, max_delay_steps=0,
                           timeout_s=3.0)
    stranger = NeighbourLink(sender_id, listen_port=base + 2, peers=[("127.0.0.1", base + 1)], seed=1,
                             max_delay_steps=0, timeout_s=3.0)
    receiver = NeighbourLink(1, listen_port=base + 1, peers=[], seed=1, max_delay_steps=0, timeout_s=3.0,
                             points=6, vehicles=5)
    try:
        sender.publish(prediction())  # a good one first: the link works
        (stranger if sender_id else sender).publish(bad)
        wait_until(lambda: receiver.poll(2.0, TS) is not None and receiver.stats.received + receiver.stats.implausible >= 2,
                   5.0, what="both predictions on loopback")
        started = time.perf_counter()
        heard = receiver.poll(2.0, TS)
        assert time.perf_counter() - started < 0.5  # no loop over (t - stamp) / Ts
        assert receiver.stats.implausible == 1, case
        assert [p.stamp_s for p in heard] == [1.0] and heard[0].sample_time_s == TS
    finally:
        for link in (sender, stranger, receiver):
            link.close()



def test_many_predictions_are_judged_as_one_by_one():
    """A step's predictions judged together (``_plausible_all``, from ``PLAUSIBLE_AT_ONCE_FROM`` on) get the same answers
    as one by one, whatever is wrong with them: random mixes of good and implausible ones (at and just past each
    limit), of one point count or several."""
    rng = np.random.default_rng(5)
    link = NeighbourLink(1, listen_port=free_base_port(), peers=[], seed=1, max_delay_steps=0, timeout_s=3.0, points=6,
                         vehicles=5)
    spoilers = [{"ts": TS * (1 + 1e-6)}, {"ts": TS * (1 + 1e-10)}, {"vid": 5}, {"stamp": 3.5}, {"stamp": 3.0},
                {"stamp": 1.0 + 2e-3 * TS}, {"stamp": 1.0 + 5e-4 * TS}, {"stamp": -3.5}, {"scale": 2.0001e4},
                {"scale": 2e4}, {"points": 3}]
    answers = set()
    try:
        for trial in range(200):
            allowed = spoilers if trial % 2 else spoilers[:-1]  # every other trial: one point count only
            predictions = [prediction(**({"vid": int(rng.integers(0, 5))}
                                         | (allowed[int(rng.integers(len(allowed)))] if rng.random() < 0.6 else {})))
                           for _ in range(int(rng.integers(PLAUSIBLE_AT_ONCE_FROM, 40)))]
            one_by_one = [link._plausible(p, TS, 2.0) for p in predictions]
            assert link._plausible_all(predictions, TS, 2.0) == one_by_one
            answers.update(one_by_one)
    finally:
        link.close()
    assert answers == {True, False}
