"""Runs over MAVLink in wind, turbulence and with real GPS: the agents' wind estimate, determinism with noise."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from formation.run.over_mavlink import fly_mavlink
from formation.scenario.loader import load_scenario
from mission.wind import wind_ne_from
from tests.bridge.bridge_harness import SCENARIOS

pytestmark = [pytest.mark.mavlink, pytest.mark.slow]

ARROW = SCENARIOS / "paper_arrow.toml"
NOISY_GPS = "[sensors]\ngps_rate_hz = 5.0\ngps_lag_ms = 200\ngps_noise_m = 1.0\nairspeed_noise_m_s = 0.5\n"


def _scenario(tmp_path: Path, duration_s: float, extra: str, plant: str = "kinematic") -> Path:
    text = ARROW.read_text(encoding="utf-8").replace("duration_s = 200.0", f"duration_s = {duration_s}")
    text = text.replace('plant = "kinematic"', f'plant = "{plant}"')
    path = tmp_path / "weather.toml"
    path.write_text(text + "\n" + extra, encoding="utf-8")
    return path


def _agent_winds(work: Path, vehicle: int) -> np.ndarray:
    """(time_s, wind north, wind east) of every step the agent logged."""
    with open(work / f"agent{vehicle}.csv", newline="", encoding="utf-8") as f:
        return np.array([[float(r["time_s"]), float(r["wind_north_m_s"]), float(r["wind_east_m_s"])]
                         for r in csv.DictReader(f)])


def test_agents_wind_converges_within_1_m_s_and_noisy_lockstep_runs_repeat(tmp_path):
    """Kinematic plant, 10 m/s from the north, GPS at 5 Hz 200 ms late with 1 m noise: every agent's wind (from its
    vehicle's WIND) is within 1 m/s of the truth from 20 s on; the run flown twice gives the same metrics."""
    path = _scenario(tmp_path, 40.0, "[wind]\nspeed_m_s = 10.0\nfrom_deg = 0.0\n" + NOISY_GPS)
    scenario = load_scenario(path)
    runs = [fly_mavlink(scenario, tmp_path / name) for name in ("first", "second")]
    truth = wind_ne_from(10.0, 0.0)
    for v in range(1, scenario.vehicles + 1):
        winds = _agent_winds(tmp_path / "first", v)
        settled = winds[winds[:, 0] >= 20.0, 1:]
        assert len(settled) >= 39
        assert np.hypot(*(settled - truth).T).max() < 1.0, f"vehicle {v}: {settled[:3]}"
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_time_s", "solver")}  # noqa: E731
    assert strip(runs[0].metrics) == strip(runs[1].metrics)
    assert np.array_equal(runs[0].record.state, runs[1].record.state)
    assert runs[0].metrics["collisions"] == 0 and runs[0].metrics["missed_deadlines"] == 0


@pytest.mark.jsbsim
def test_turbulence_and_noise_lockstep_runs_repeat_on_jsbsim(tmp_path):
    path = _scenario(tmp_path, 20.0, '[wind]\nspeed_m_s = 5.0\nfrom_deg = 90.0\nturbulence = "moderate"\n' + NOISY_GPS,
                     plant="jsbsim")
    scenario = load_scenario(path)
    runs = [fly_mavlink(scenario, tmp_path / name) for name in ("first", "second")]
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_time_s", "solver")}  # noqa: E731
    assert strip(runs[0].metrics) == strip(runs[1].metrics)
    assert np.array_equal(runs[0].record.state, runs[1].record.state)
    airspeed_swing = np.ptp(runs[0].record.state[:, :, 3], axis=0)
    assert math.isfinite(airspeed_swing.max()) and airspeed_swing.max() > 1.0  # the turbulence did buffet them
