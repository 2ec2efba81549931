"""formation bench-scale: the scenario grown to N aircraft in a file both transports read; the rows it writes."""

import json
import sys

import pytest

from formation.bench.scale_bench import bench_scale, scaled_scenario_file
from formation.scenario import load_scenario
from tests.paths import SCENARIOS


def test_the_grown_scenario_has_n_aircraft_and_the_duration(tmp_path):
    path = scaled_scenario_file(SCENARIOS / "arrow20.toml", 7, 12.5, tmp_path)
    s = load_scenario(path)
    assert s.vehicles == 7 and s.duration_s == 12.5 and path.parent == tmp_path
    with pytest.raises(ValueError, match="generated formation"):
        scaled_scenario_file(SCENARIOS / "paper_arrow.toml", 7, 12.5, tmp_path)  # listed slots: no count to grow


@pytest.mark.slow
def test_bench_scale_in_one_process_writes_a_row_per_count(tmp_path, capsys):
    rows = bench_scale(SCENARIOS / "arrow20.toml", [2, 4], 5.0, tmp_path, sys.stdout, mavlink=False)
    assert [(r["aircraft"], r["transport"]) for r in rows] == [(2, "inprocess"), (4, "inprocess")]
    assert all(r["wall_s"] > 0 and r["real_time_factor"] > 0 and r["collisions"] == 0 for r in rows)
    saved = json.loads((tmp_path / "scale.json").read_text())
    assert saved["rows"] == rows and (tmp_path / "scale.png").stat().st_size > 1000
    assert (tmp_path / "scale.md").read_text().count("| inprocess |") == 2
