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


@pytest.mark.parametrize("vehicles", [5, 12, pytest.param(100, marks=pytest.mark.slow)])
def test_every_figure_keeps_its_texts_and_legends_on_the_canvas(tmp_path, monkeypatch, vehicles):
    """The margins are fixed (no layout engine): tick labels, axis labels, titles and legends beside the axes (columns
    of them at 100 aircraft) must all fall within the figure, or the PNG cuts them off."""
    from formation.results import plots

    checked = []
    save = plots.save_figure

    def check_then_save(fig, path):
        renderer = fig.canvas.get_renderer()
        page = fig.bbox
        for ax in fig.axes:
            legend = ax.get_legend()
            boxes = [ax.get_tightbbox(renderer)] + ([legend.get_window_extent(renderer)] if legend else [])
            for box in boxes:
                assert page.x0 - 1 <= box.x0 and box.x1 <= page.x1 + 1, (path.name, box, page)
                assert page.y0 - 1 <= box.y0 and box.y1 <= page.y1 + 1, (path.name, box, page)
        checked.append(path.name)
        save(fig, path)

    monkeypatch.setattr(plots, "save_figure", check_then_save)
    record = _record(n_vehicles=vehicles, duration_s=10.0)
    write_plots(tmp_path, record, OBSTACLES, collision_distance_m=40.0, protected_distance_m=400.0)
    assert checked == list(PLOT_NAMES)
