"""`formation run` end to end on a short scenario: the run directory contract of RESULTS.md."""

import csv
import json
from pathlib import Path

import pytest

from formation.cli.main import main
from formation.results.record import TRAJECTORY_COLUMNS
from tests.paths import ROOT

METRIC_KEYS = {
    "scenario", "plant", "transport", "seed", "vehicles", "sim_time_s", "wall_time_s", "rendezvous_time_s",
    "formation_error_rms_m", "formation_error_max_m", "min_separation_m", "min_obstacle_clearance_m", "collisions",
    "obstacle_incursions", "command_violations", "obstacle_avoidance_steps", "collision_avoidance_steps", "solver",
    "per_vehicle",
}


def short_scenario(tmp_path: Path, seconds: float) -> Path:
    text = (ROOT / "formation" / "scenarios" / "paper_arrow.toml").read_text()
    text = text.replace("duration_s = 200.0", f"duration_s = {seconds}")
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_run_writes_the_run_directory(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(short_scenario(tmp_path, 10.0)), "--out", str(out), "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert "t =" in printed and "rendezvous time" in printed  # progress and summary
    names = {p.name for p in out.iterdir()}
    assert names == {"metrics.json", "trajectory.csv", "trajectories.png", "controls.png", "distance_error.png",
                     "separation.png"}
    metrics = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS <= set(metrics)
    assert metrics["seed"] == 3 and metrics["vehicles"] == 5 and metrics["sim_time_s"] == 10.0
    assert metrics["transport"] == "inprocess" and metrics["plant"] == "kinematic"
    assert set(metrics["solver"]) >= {"name", "solves", "failures", "median_ms", "p99_ms", "max_ms"}
    assert metrics["solver"]["solves"] == 5 * 20
    assert metrics["command_violations"] == 0
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == TRAJECTORY_COLUMNS
    assert len(rows) == 1 + 5 * 20
    # the recorded distance error is the distance to the slot
    first = dict(zip(rows[0], rows[1]))
    dx = float(first["x_m"]) - float(first["x_des_m"])
    dy = float(first["y_m"]) - float(first["y_des_m"])
    assert abs((dx * dx + dy * dy) ** 0.5 - float(first["distance_error_m"])) < 1e-3 * float(first["distance_error_m"])


@pytest.mark.slow
def test_same_seed_same_flight_other_seed_other_flight(tmp_path):
    from formation.run.inprocess import fly_inprocess
    from formation.scenario.loader import load_scenario

    sc = load_scenario(short_scenario(tmp_path, 3.0))
    a = fly_inprocess(sc).record
    b = fly_inprocess(sc).record
    c = fly_inprocess(sc.with_overrides(seed=sc.seed + 1)).record
    assert (a.state == b.state).all()
    assert not (a.state[0] == c.state[0]).all()
