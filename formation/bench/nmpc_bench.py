"""Benchmark scene of the NMPC step: obstacles and four neighbours active (``formation bench`` runs it per solver).

Prints measured figures (no pass/fail: machines are noisy). The scene: a UAV 2 km behind its
slot, an obstacle dead ahead inside l_D, four neighbours flying alongside within 2 d_D, also
avoiding the obstacle and with smaller errors (so this UAV yields to all four); it is reset every 10 s so that the
penalties stay switched on.
"""

from __future__ import annotations

import math
import time

import numpy as np

from controller import FormationNmpc, ProblemCache
from controller.neighbours import NeighbourPrediction
from formation.scenario import Scenario
from native.c_compiler import CachedCCompiler
from sim.kinematic_plant import KinematicAircraft

__all__ = ["bench_step"]


def bench_step(scenario: Scenario, solver: str, steps: int = 600) -> dict:
    """Time ``steps`` NMPC steps of UAV 1 with ``solver`` in the scene of this module; return the figures (ms).

    Solve times are the solver's own; step times are the wall time of the whole ``step`` call.
    Also returns the fraction of steps with the obstacle penalty on and the mean number of
    neighbours yielded to.
    """
    settings = scenario.with_overrides(solver=solver).nmpc
    mission = scenario.mission(0)
    problems = ProblemCache(CachedCCompiler())
    nmpc = FormationNmpc(settings, mission, problems, time.perf_counter)
    obstacle = max(scenario.obstacles, key=lambda o: o.radius_m)
    ts = settings.sample_time_s
    # start 1.5 km short of the obstacle's boundary, flying straight at its centre
    course = 0.0
    start = np.array([obstacle.north_m - obstacle.radius_m - 1500.0, obstacle.east_m, course, 150.0, 0.0])
    offsets = [(-250.0, -250.0), (-250.0, 250.0), (150.0, -300.0), (150.0, 300.0)]  # (forward, right) m
    solve_ms, step_ms, obstacle_on, neighbours_on, failures = [], [], [], [], 0
    aircraft = KinematicAircraft(start, scenario.plant)
    t0 = 50.0
    for k in range(steps):
        if k % int(10 / ts) == 0:
            aircraft = KinematicAircraft(start, scenario.plant)
            nmpc = FormationNmpc(settings, mission, problems, time.perf_counter) if k == 0 else nmpc
        t = t0 + k * ts
        x = aircraft.state
        heard = []
        for vid, (fwd, right) in enumerate(offsets, start=1):
            c, s = math.cos(x[2]), math.sin(x[2])
            p0 = x[:2] + fwd * np.array([c, s]) + right * np.array([-s, c])
            vel = 150.0 * np.array([c, s])
            positions = np.array([p0 + vel * ts * (i - 1) for i in range(settings.horizon_steps + 1)])
            # they avoid the obstacle too, with smaller errors: this UAV yields to all four
            heard.append(NeighbourPrediction(vid, t - ts, ts, positions, 1.0, True))
        wall = time.perf_counter()
        result = nmpc.step(t, x, heard)
        step_ms.append((time.perf_counter() - wall) * 1e3)
        solve_ms.append(result.solve_time_s * 1e3)
        failures += not result.ok
        obstacle_on.append(result.avoiding_obstacle)
        neighbours_on.append(len(result.yielding_to))
        aircraft.advance(result.command, ts)
    solve = np.array(solve_ms)
    whole = np.array(step_ms)
    return {
        "solver": solver, "steps": steps, "failures": failures,
        "solve_median_ms": float(np.median(solve)), "solve_p99_ms": float(np.percentile(solve, 99)),
        "solve_max_ms": float(solve.max()),
        "step_median_ms": float(np.median(whole)), "step_p99_ms": float(np.percentile(whole, 99)),
        "obstacle_active_fraction": float(np.mean(obstacle_on)),
        "mean_neighbours_active": float(np.mean(neighbours_on)),
    }
