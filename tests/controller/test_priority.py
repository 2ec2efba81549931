"""Priority rule (Section 3.3): obstacle avoiders first, then smaller error, then smaller id."""

import pytest

from controller.priority import has_priority_over, priority_key


def test_smaller_error_has_priority():
    assert has_priority_over(priority_key(3, 10.0, False), priority_key(1, 50.0, False))
    assert not has_priority_over(priority_key(1, 50.0, False), priority_key(3, 10.0, False))


def test_obstacle_avoider_has_highest_priority():
    assert has_priority_over(priority_key(4, 900.0, True), priority_key(0, 1.0, False))


def test_ties_are_broken_by_id_identically_on_both_sides():
    a, b = priority_key(2, 12.3401, False), priority_key(5, 12.3399, False)  # equal at 1 cm
    assert has_priority_over(a, b) and not has_priority_over(b, a)


def test_exactly_one_of_two_yields():
    keys = [priority_key(i, e, o) for i, (e, o) in enumerate([(5, False), (5, False), (1, True), (0.5, False)])]
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            assert has_priority_over(a, b) != has_priority_over(b, a)


def test_a_vehicle_is_not_its_own_neighbour():
    with pytest.raises(ValueError, match="own neighbour"):
        has_priority_over(priority_key(1, 1.0, False), priority_key(1, 2.0, False))
