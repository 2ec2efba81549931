"""The formation generators' geometry: spacing, centring, order, and the paper's arrow."""

import itertools
import math

import numpy as np
import pytest

from mission.formations import FormationShape, arrow_slots, grid_slots, line_slots
from mission.setting_error import SettingError

SPACING = 500.0


def points(slots):
    return np.array([(s.right_m, s.forward_m) for s in slots])


def nearest_neighbour_distances(p):
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


@pytest.mark.parametrize("generator", [arrow_slots, line_slots, grid_slots])
@pytest.mark.parametrize("count", [1, 2, 5, 20, 50])
def test_slots_are_centred_and_a_spacing_apart(generator, count):
    p = points(generator(count, SPACING))
    assert len(p) == count
    np.testing.assert_allclose(p.mean(axis=0), 0.0, atol=1e-9)  # the reference point is the centroid
    if count > 1:
        np.testing.assert_allclose(nearest_neighbour_distances(p), SPACING)
        assert min(np.linalg.norm(a - b) for a, b in itertools.combinations(p, 2)) == pytest.approx(SPACING)


def test_the_five_slot_arrow_is_the_papers_up_to_where_the_reference_point_sits():
    paper = np.array([[0.0, 0.577], [-0.25, 0.144], [0.25, 0.144], [-0.5, -0.288], [0.5, -0.288]]) * 1000.0
    p = points(arrow_slots(5, SPACING))
    shift = paper.mean(axis=0) - p.mean(axis=0)
    np.testing.assert_allclose(p + shift, paper, atol=1.0)  # 0.577 km is 1 km / sqrt(3), printed to 1 m


def test_arrow_order_is_tip_first_then_rows_left_before_right():
    p = points(arrow_slots(6, SPACING))
    p = p - p[0]  # from the tip (the centring moves an uneven arrow sideways)
    assert p[1:, 1].max() < 0
    assert p[1, 0] == pytest.approx(-SPACING / 2) and p[2, 0] == pytest.approx(SPACING / 2)
    assert p[3, 1] == pytest.approx(p[1, 1] - SPACING * math.sqrt(3) / 2)
    assert p[5, 0] == pytest.approx(-1.5 * SPACING)  # a short last row starts on the left


def test_grid_rows_and_columns():
    p = points(grid_slots(50, SPACING))  # 8 columns, 7 rows (the last with 2)
    assert len(np.unique(np.round(p[:, 0]))) == 8 and len(np.unique(np.round(p[:, 1]))) == 7
    line = points(line_slots(4, SPACING))
    assert np.all(line[:, 1] == 0.0) and np.all(np.diff(line[:, 0]) == SPACING)


@pytest.mark.parametrize("kwargs, field", [
    ({"shape": "circle", "count": 5, "spacing_m": SPACING}, "shape"),
    ({"shape": "arrow", "count": 0, "spacing_m": SPACING}, "count"),
    ({"shape": "arrow", "count": 5, "spacing_m": -1.0}, "spacing_m"),
])
def test_bad_shapes_are_refused(kwargs, field):
    with pytest.raises(SettingError) as err:
        FormationShape(**kwargs)
    assert err.value.field == field
