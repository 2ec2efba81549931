"""formation weather: the conditions of the table, relative to the reference's course; one condition flown."""

import pytest

from formation.run.weather import GPS_5HZ, conditions, fly_condition, weather_table
from mission.wind import wind_ne_from
from tests.paths import SCENARIOS


def test_conditions_are_relative_to_the_reference_course():
    rows = conditions(90.0)  # flying east
    assert rows[0].wind.still and rows[0].sensors.ideal
    by_label = {c.label: c for c in rows}
    ahead = by_label["10 m/s from ahead (90 deg)"].wind
    assert ahead.steady_ne == pytest.approx(wind_ne_from(10.0, 90.0))  # a headwind blows west
    assert ahead.steady_ne[1] == pytest.approx(-10.0)
    assert by_label["10 m/s from behind (270 deg)"].wind.steady_ne[1] == pytest.approx(10.0)
    assert by_label["15 m/s from the left (0 deg)"].wind.steady_ne[0] == pytest.approx(-15.0)  # from the north
    assert [c.wind.turbulence for c in rows if "turbulence" in c.label] == ["light", "moderate"]
    assert rows[-1].sensors == GPS_5HZ and len(rows) == 1 + 9 + 2 + 1


@pytest.mark.slow
def test_a_crosswind_condition_flies_and_reports(tmp_path):
    side = next(c for c in conditions(90.0) if c.label.startswith("10 m/s from the left"))
    m = fly_condition(str(SCENARIOS / "paper_arrow.toml"), 1, "kinematic", side)
    assert m["condition"] == side.label
    assert m["weather"]["wind"] == {**m["weather"]["wind"], "speed_m_s": 10.0, "from_deg": 0.0, "turbulence": "none"}
    assert m["weather"]["sensors"]["gps_rate_hz"] == 0.0  # ideal: metrics.json says what the run flew in
    assert m["collisions"] == 0 and m["obstacle_incursions"] == 0
    assert m["formation_error_max_settled_m"] < 15.0  # the bar for 10 m/s of crosswind (here: kinematic)
    row = {"condition": side.label, "seeds": 1, "successes": 1, "runs_with_collision": 0, "runs_with_incursion": 0,
           "median_rendezvous_time_s": m["rendezvous_time_s"], "median_settled_error_m": 8.4,
           "worst_settled_error_m": 8.4, "median_error_rms_m": 3.9, "worst_min_separation_m": 175.3,
           "solver_failures": 0, "solves": 2000}
    table = weather_table([row])
    assert table.splitlines()[2].startswith(f"| {side.label} | 1 | 1 | 0 | 0 |") and "8.4 / 8.4" in table


def test_weather_on_the_kinematic_plant_leaves_turbulence_out_with_one_line(tmp_path, capsys):
    from formation.cli.main import main

    code = main(["weather", str(SCENARIOS / "paper_arrow.toml"), "--plant", "kinematic", "--only", "turbulence",
                 "--seeds", "1", "--out", str(tmp_path / "w")])
    captured = capsys.readouterr()
    assert code == 2 and "no condition to fly on kinematic among --only turbulence" in captured.err
    assert "left out: light turbulence" in captured.out and "Traceback" not in captured.err
    assert not (tmp_path / "w").exists()
