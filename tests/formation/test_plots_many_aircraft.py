"""Run plots of 10 to 50 aircraft: no layout warnings, and the closest pairs named on separation.png."""

from __future__ import annotations

import warnings

import matplotlib
import pytest

from formation.results.plots import CLOSEST_PAIRS, PLOT_NAMES, _separations, write_plots
from tests.formation.test_plots import OBSTACLES, _record


@pytest.mark.parametrize("vehicles", [12, pytest.param(50, marks=pytest.mark.slow)])
def test_many_aircraft_plot_without_warnings(tmp_path, vehicles):
    record = _record(n_vehicles=vehicles, duration_s=20.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # tight_layout's "not compatible" warning, or any other, fails the test
        paths = write_plots(tmp_path, record, OBSTACLES, collision_distance_m=40.0, protected_distance_m=400.0)
    assert [p.name for p in paths] == list(PLOT_NAMES)
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_separation_names_the_closest_pairs_only():
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    record = _record(n_vehicles=12, duration_s=10.0)  # 200 m apart in north: UAVk-UAVk+1 pairs are closest
    fig, ax = plt.subplots()
    _separations(ax, record, 40.0, 400.0)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close(fig)
    pairs = [label for label in labels if label.startswith("UAV")]
    assert len(pairs) == CLOSEST_PAIRS
    assert set(pairs) <= {f"UAV{i}-UAV{i + 1}" for i in range(1, 12)}
    assert f"the other {66 - CLOSEST_PAIRS} pairs" in labels
