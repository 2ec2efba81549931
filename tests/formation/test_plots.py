"""write_plots draws the four RESULTS.md figures from a synthetic RunRecord."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from formation.results.plots import write_plots
from formation.results.record import RunRecord

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
OBSTACLES = [(300.0, 5000.0, 400.0)]   # (north_m, east_m, radius_m)


def _record(n_vehicles: int = 3, duration_s: float = 60.0, ts: float = 0.5) -> RunRecord:
    """Vehicles flying straight east at 150 m/s, 200 m apart north, slots converging."""
    t = np.arange(0.0, duration_s + ts / 2, ts)
    k, v = t.size, n_vehicles
    state = np.zeros((k, v, 5))
    state[:, :, 0] = 200.0 * np.arange(v)[None, :]       # north
    state[:, :, 1] = 150.0 * t[:, None]                  # east
    state[:, :, 2] = np.pi / 2                           # heading east
    state[:, :, 3] = 150.0
    state[:, :, 4] = np.radians(5.0) * np.sin(0.1 * t)[:, None]
    command = np.stack([state[:, :, 3] + 2.0, state[:, :, 4] * 1.2], axis=2)
    desired = state[:, :, :2].copy()
    desired[:, :, 0] += 300.0 * np.exp(-t / 15.0)[:, None] * (1 + np.arange(v))[None, :]
    avoid = np.zeros((k, v), dtype=bool)
    avoid[20:40, 1] = True
    return RunRecord(
        sample_time_s=ts,
        vehicle_ids=tuple(range(v)),
        time_s=t,
        state=state,
        command=command,
        initial_command=command[0].copy(),
        desired_ne=desired,
        priority=np.tile(np.arange(1, v + 1), (k, 1)),
        solve_time_ms=np.full((k, v), 3.0),
        solver_ok=np.ones((k, v), dtype=bool),
        obstacle_avoidance=avoid,
        collision_avoidance=np.zeros((k, v), dtype=bool),
    )


def test_write_plots_makes_four_pngs(tmp_path: pathlib.Path) -> None:
    paths = write_plots(tmp_path, _record(), OBSTACLES, collision_distance_m=60.0,
                        protected_distance_m=150.0, title="synthetic")
    names = ["trajectories.png", "controls.png", "distance_error.png", "separation.png"]
    assert [p.name for p in paths] == names
    for p in paths:
        assert p.parent == tmp_path and p.is_file()
        data = p.read_bytes()
        assert data[:8] == PNG_SIGNATURE, p
        assert len(data) > 10_000, (p, len(data))


@pytest.mark.parametrize("bad", [3, -1, 99])
def test_focus_vehicle_out_of_range(tmp_path: pathlib.Path, bad: int) -> None:
    with pytest.raises(ValueError, match="focus_vehicle.*out of range"):
        write_plots(tmp_path, _record(), OBSTACLES, collision_distance_m=60.0,
                    protected_distance_m=150.0, focus_vehicle=bad)
    assert not list(tmp_path.iterdir())


def test_plots_drawn_in_two_processes_are_the_same_files(tmp_path: pathlib.Path) -> None:
    record = _record()
    serial = write_plots(tmp_path / "serial", record, OBSTACLES, collision_distance_m=40.0, protected_distance_m=400.0)
    parallel = write_plots(tmp_path / "parallel", record, OBSTACLES, collision_distance_m=40.0,
                           protected_distance_m=400.0, parallel=True)
    assert [p.name for p in serial] == [p.name for p in parallel]
    for a, b in zip(serial, parallel):
        assert a.read_bytes() == b.read_bytes()
