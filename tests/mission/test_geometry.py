"""Eq. (2.2) and (2.4): the reference point and the slots that rotate with it."""

import math

import numpy as np
import pytest

from mission.geometry import SlotOffset, slot_position
from mission.reference import ReferenceTrajectory, TurnSegment


def test_slot_rotates_with_the_course():
    tip = SlotOffset(right_m=0.0, forward_m=577.0)
    right = SlotOffset(right_m=500.0, forward_m=-288.0)
    # course east (90 deg): forward is east, right is south
    n, e = slot_position(0.0, 0.0, math.cos(math.pi / 2), math.sin(math.pi / 2), tip)
    assert (n, e) == pytest.approx((0.0, 577.0), abs=1e-9)
    n, e = slot_position(0.0, 0.0, math.cos(math.pi / 2), math.sin(math.pi / 2), right)
    assert (n, e) == pytest.approx((-500.0, -288.0), abs=1e-9)
    # course north: right is east
    n, e = slot_position(10.0, 20.0, 1.0, 0.0, right)
    assert (n, e) == pytest.approx((10.0 - 288.0, 20.0 + 500.0), abs=1e-9)
    # any course: distance to the reference is preserved
    for psi in np.linspace(-3, 3, 13):
        n, e = slot_position(0.0, 0.0, math.cos(psi), math.sin(psi), right)
        assert math.hypot(n, e) == pytest.approx(math.hypot(500.0, 288.0))


def test_reference_arc_matches_numerical_integration():
    ref = ReferenceTrajectory(4000.0, 3000.0, math.pi / 2, 150.0, (TurnSegment(10.0, 40.0, 0.02),), 0.035)
    n, e, psi, dt = 4000.0, 3000.0, math.pi / 2, 1e-3
    for i in range(int(50 / dt)):
        t = (i + 0.5) * dt
        w = ref.turn_rate(t)
        n += 150.0 * math.cos(psi + w * dt / 2) * dt
        e += 150.0 * math.sin(psi + w * dt / 2) * dt
        psi += w * dt
    s = ref.at(50.0)
    assert (s.north_m, s.east_m, s.psi_rad) == pytest.approx((n, e, psi), abs=1e-3)
    assert s.psi_rad == pytest.approx(math.pi / 2 + 0.6)


def test_reference_rejects_a_turn_beyond_w_max():
    with pytest.raises(ValueError, match=r"turns\[0\]\.rate_rad_s = 0\.05: must not exceed max_turn_rate_rad_s = 0\.035"):
        ReferenceTrajectory(0, 0, 0, 150, (TurnSegment(0, 10, 0.05),), 0.035)


def test_vectorised_reference_sample_equals_at_bit_for_bit():
    import numpy as np

    from mission.reference import ReferenceTrajectory, TurnSegment

    ref = ReferenceTrajectory(4000.0, 3000.0, 1.5708, 150.0,
                              (TurnSegment(100.0, 175.0, 0.02), TurnSegment(180.0, 190.0, -0.03)), 0.035)
    times = np.concatenate([[0.0, 100.0, 175.0, 180.0, 190.0], np.random.default_rng(5).uniform(0, 250, 400)])
    rows = ref.sample(times)
    for t, row in zip(times, rows):
        s = ref.at(float(t))
        assert tuple(row) == (s.north_m, s.east_m, s.psi_rad, s.speed_m_s, s.turn_rate_rad_s), t
