"""Benchmark of the plants alone: the scenario's aircraft stepped at their native rate, no controller.

Each aircraft flies a slow roll weave (+-20 deg every 10 s) at the scenario's reference speed,
in chunks of one control period, as a run does (positions read out at every step, for the
truth monitor; the full state at the end of each period), all together as the runners step
them (``sim.fleet``: kinematic aircraft as one array, in C when a compiler is found) and, for comparison, one
by one. Prints the
real-time factor (simulated seconds per wall second for all aircraft together) and the cost of
one aircraft-step; for JSBSim also the factor of FGFDMExec.run alone, 200 s more of flight.
"""

from __future__ import annotations

import math
import time
from typing import TextIO

import numpy as np

from formation.run.plants import build_aircraft
from formation.scenario import Scenario, initial_states
from sim.fleet import advance_positions_together
from sim.native_kinematics import NativeKinematics

__all__ = ["bench_plant"]


def _weave(aircraft: list, ts: float, v: float, chunks: int, together: bool,
           native: NativeKinematics | None = None) -> tuple[float, int]:
    """(wall s, aircraft-steps) of ``chunks`` control periods of the roll weave."""
    fine_steps = 0
    wall = time.perf_counter()
    for k in range(chunks):
        roll = math.radians(20.0) * (1 if (k * ts) % 20.0 < 10.0 else -1)
        if together:
            commands = np.tile([v, roll], (len(aircraft), 1))
            fine_steps += (len(advance_positions_together(aircraft, commands, ts, native)) - 1) * len(aircraft)
        else:
            for a in aircraft:
                fine_steps += len(a.advance_positions(np.array([v, roll]), ts)) - 1
    return time.perf_counter() - wall, fine_steps


def bench_plant(scenario: Scenario, simulated_s: float = 200.0) -> dict:
    """Step every aircraft of ``scenario`` (its plant) for ``simulated_s``; returns the measured figures."""
    build_start = time.perf_counter()
    aircraft = build_aircraft(scenario, initial_states(scenario, scenario.seed))
    build_s = time.perf_counter() - build_start
    ts = scenario.nmpc.sample_time_s
    v = scenario.reference.speed_m_s
    chunks = int(round(simulated_s / ts))
    native = NativeKinematics.load() if all(a.kind == "kinematic" for a in aircraft) else None  # as the runs step them
    wall, fine_steps = _weave(aircraft, ts, v, chunks, together=True, native=native)
    if all(a.kind == "kinematic" for a in aircraft):  # JSBSim aircraft advance one by one either way
        alone_wall, alone_steps = _weave(build_aircraft(scenario, initial_states(scenario, scenario.seed)), ts, v,
                                         chunks, together=False)
    else:
        alone_wall, alone_steps = wall, fine_steps
    stepping = {}
    if all(a.kind == "jsbsim" for a in aircraft):  # JSBSim: its own stepping, without reading any state out
        start = time.perf_counter()
        for a in aircraft:
            a.step_model(simulated_s)
        stepping = {"fdm_run_real_time_factor": simulated_s / (time.perf_counter() - start)}
    return stepping | {
        "plant": scenario.plant_spec, "aircraft": len(aircraft), "simulated_s": simulated_s,
        "rate_hz": fine_steps / len(aircraft) / simulated_s, "wall_s": wall, "build_s": build_s,
        "real_time_factor": simulated_s / wall, "us_per_aircraft_step": wall / fine_steps * 1e6,
        "one_by_one_us_per_aircraft_step": alone_wall / alone_steps * 1e6, "compiled": native is not None,
    }


def print_plant_bench(figures: dict, stream: TextIO) -> None:
    """Print ``bench_plant``'s figures on one or two lines."""
    f = figures
    how = " (compiled C; one by one in numpy)" if f.get("compiled") else ""
    print(f"  {f['plant']:14s} {f['aircraft']} aircraft at {f['rate_hz']:.0f} Hz{how}: {f['simulated_s']:.0f} s simulated in "
          f"{f['wall_s']:.2f} s wall = {f['real_time_factor']:.0f}x real time for all together, "
          f"{f['us_per_aircraft_step']:.1f} us per aircraft-step (one by one: "
          f"{f['one_by_one_us_per_aircraft_step']:.1f} us; load and trim: {f['build_s']:.2f} s)", file=stream, flush=True)
    if "fdm_run_real_time_factor" in f:
        print(f"  {'':14s} JSBSim's own stepping (FGFDMExec.run with the inner loop, no state read-out): "
              f"{f['fdm_run_real_time_factor']:.0f}x real time for all together", file=stream, flush=True)
