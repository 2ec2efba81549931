"""Benchmark of the NMPC step (obstacles and four neighbours active, every solver), the plants, whole runs.

Prints measured figures (no pass/fail: machines are noisy). The scene: a UAV 2 km behind its
slot, an obstacle dead ahead inside l_D, four neighbours flying alongside within 2 d_D, also
avoiding the obstacle and with smaller errors (so this UAV yields to all four); it is reset every 10 s so that the
penalties stay switched on.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import TextIO

import numpy as np

from controller import FormationNmpc
from controller.neighbours import NeighbourPrediction
from formation.scenario import KINEMATIC, Scenario, jsbsim_plant_of
from sim.kinematic_plant import KinematicAircraft

__all__ = ["bench_step", "run_bench"]


def bench_step(scenario: Scenario, solver: str, steps: int = 600) -> dict:
    """Time ``steps`` NMPC steps of UAV 1 with ``solver`` in the scene of this module; return the figures (ms).

    Solve times are the solver's own; step times are the wall time of the whole ``step`` call.
    Also returns the fraction of steps with the obstacle penalty on and the mean number of
    neighbours yielded to.
    """
    settings = scenario.with_overrides(solver=solver).nmpc
    mission = scenario.mission(0)
    nmpc = FormationNmpc(settings, mission)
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
            nmpc = FormationNmpc(settings, mission) if k == 0 else nmpc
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


def _whole_run(scenario: Scenario, name: str, label: str, stream: TextIO, **identity) -> dict:
    """Fly ``scenario`` whole in this process and print its timing as ``whole <name> run with <label>``.

    Returns ``identity`` followed by the run's wall time (s), failed solves and solve times (ms).
    """
    from formation.run.inprocess import fly_inprocess

    m = fly_inprocess(scenario).metrics
    figures = {**identity, "wall_time_s": m["wall_time_s"], "failures": m["solver"]["failures"],
               "median_ms": m["solver"]["median_ms"], "p99_ms": m["solver"]["p99_ms"]}
    print(f"  whole {name} run with {label}: {m['wall_time_s']:.2f} s wall for {m['sim_time_s']:.0f} s "
          f"simulated, {m['solver']['failures']} failed solves of {m['solver']['solves']}", file=stream, flush=True)
    return figures


def run_bench(scenario: Scenario, solvers: list[str], stream: TextIO, out: Path | None = None) -> dict:
    """Print and return the figures of the NMPC step per solver, whole runs, and the plants alone.

    Whole runs are flown with every solver but uno, then with the scenario's JSBSim aircraft
    (or the default jet). The figures are also written as JSON to ``out`` if given.
    """
    print(f"NMPC step, {scenario.name}: obstacle ahead, 4 neighbours inside 2 d_D, N = {scenario.nmpc.horizon_steps}",
          file=stream)
    print(f"  {'solver':10s} {'solve median':>12s} {'p99':>8s} {'max':>8s} {'step median':>12s} {'p99':>8s} "
          f"{'failures':>9s} {'obstacle on':>12s} {'neighbours on':>14s}", file=stream)
    figures = {"step": [], "run": []}
    for solver in solvers:
        r = bench_step(scenario, solver)
        figures["step"].append(r)
        print(f"  {solver:10s} {r['solve_median_ms']:9.3f} ms {r['solve_p99_ms']:8.3f} {r['solve_max_ms']:8.3f} "
              f"{r['step_median_ms']:9.3f} ms {r['step_p99_ms']:8.3f} {r['failures']:5d}/{r['steps']} "
              f"{100 * r['obstacle_active_fraction']:11.0f}% {r['mean_neighbours_active']:14.2f}", file=stream, flush=True)
    for solver in solvers:
        if solver == "uno":
            continue  # ~15 ms per solve: a whole run takes minutes; its step figures above say enough
        figures["run"].append(_whole_run(scenario.with_overrides(solver=solver), scenario.name, solver, stream,
                                         solver=solver))
    from formation.bench.plant_bench import bench_plant, print_plant_bench

    print("Plants alone (no controller), 200 s of the scenario's start:", file=stream)
    figures["plant"] = []
    jsbsim = scenario.with_overrides(plant=jsbsim_plant_of(scenario))
    for plant_scenario in (scenario.with_overrides(plant=KINEMATIC), jsbsim):
        figures["plant"].append(bench_plant(plant_scenario))
        print_plant_bench(figures["plant"][-1], stream)
    figures["run"].append(_whole_run(jsbsim, scenario.name, f"{jsbsim.plant_spec} and {jsbsim.nmpc.solver}", stream,
                                     solver=jsbsim.nmpc.solver, plant=jsbsim.plant_spec))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    return figures
