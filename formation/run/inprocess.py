"""Fly a scenario in one process: one NMPC per vehicle, the plants, the delayed exchange.

Each controller sees only its own state and the predictions its neighbours sent it
through ``DelayedExchange``; the loop reads like the physics:

    command = nmpc.step(t, own_state, heard_predictions, wind_estimate)
    exchange.publish(prediction)
    plant.advance(command, Ts)

The controller gets what an agent would: the state as the vehicle's sensors show it
(``sim.sensors``, seeded as the endpoints seed theirs) and the autopilot's wind estimate
(``mission.wind.WindEstimator``, to 1 cm/s, as the endpoint's WIND message carries it). With
ideal sensors and a zero estimate (still air on the kinematic plant) that is the plant's own
state; on JSBSim the estimate is what an autopilot assuming no sideslip gets (near zero in still air), and the
state is built from it. The record and the truth keep the
true states. With ideal sensors the sensors sample once a control step; with real ones every
50 ms, as the bridge's world does.
"""

from __future__ import annotations

import time
from functools import partial
from typing import Callable

import numpy as np

from controller import FormationNmpc, ProblemCache
from controller.neighbours import NeighbourTable
from formation.results.metrics import compute_metrics, weather_of
from formation.results.record import RunRecord, priority_ranks
from formation.results.truth import TruthSummary
from formation.run.exchange import DelayedExchange
from formation.run.plants import build_aircraft, sensor_seed
from formation.run.result import RunResult
from formation.scenario import KINEMATIC, Scenario, initial_states
from mission.physics import nearest_angle
from mission.wind import WindEstimator, air_relative, to_centimetres
from native.c_compiler import CachedCCompiler
from sim.fleet import advance_positions_together
from sim.kinematic_plant import KinematicAircraft
from sim.native_kinematics import NativeKinematics
from sim.plant_process import PlantProcess, RemoteAircraft
from sim.sensors import SensorModel
from sim.truth import TruthMonitor

__all__ = ["fly_inprocess"]


def fly_inprocess(scenario: Scenario, progress: Callable[[int, int, dict], None] | None = None,
                  plant_process: bool = False) -> RunResult:
    """Fly ``scenario`` (its seed, penalty, solver and plant) in this process; return its record and metrics.

    ``progress(done_steps, total_steps, info)`` is called after every control step, with ``info``
    holding ``t_s`` (the time reached) and ``max_error_m`` (the largest distance error then).
    ``plant_process``: JSBSim aircraft fly in a child process (``sim.plant_process``), each one's step
    begun as soon as its controller has the command: the same numbers, sooner on a machine with a core
    to spare (not for a process of a pool that keeps every core busy; kinematic aircraft stay here).
    """
    wall_start = time.perf_counter()
    x0 = initial_states(scenario, scenario.seed)
    if not (plant_process and scenario.plant_spec != KINEMATIC):
        return _fly(scenario, build_aircraft(scenario, x0), None, progress, wall_start)
    with PlantProcess(partial(build_aircraft, scenario, x0)) as plants:  # the child builds them meanwhile
        return _fly(scenario, None, plants, progress, wall_start)


def _fly(scenario: Scenario, aircraft: list | None, plants: PlantProcess | None,
         progress: Callable[[int, int, dict], None] | None, wall_start: float) -> RunResult:
    """``fly_inprocess`` with its ``aircraft`` built, or with ``plants``, the process that builds and flies them (read
    once the controllers are built)."""
    ts = scenario.nmpc.sample_time_s
    ids = tuple(range(scenario.vehicles))
    compiler = CachedCCompiler()  # C compiled once per machine, when a compiler is found: the same numbers, faster
    problems = ProblemCache(compiler)  # one NLP for all
    controllers = [FormationNmpc(scenario.nmpc, scenario.mission(v), problems, time.perf_counter) for v in ids]
    tables = [NeighbourTable(v, scenario.nmpc.neighbour_timeout_s) for v in ids]
    exchange = DelayedExchange(ids, scenario.delay_max_steps, scenario.seed)
    truth = TruthMonitor(len(ids), scenario.obstacles, 2 * scenario.nmpc.safety.collision_radius_m)
    views = [_VehicleView(SensorModel(scenario.sensors, sensor_seed(scenario, v))) for v in ids]
    if plants is not None:
        aircraft = plants.aircraft
    native = NativeKinematics.load(compiler) if any(isinstance(a, KinematicAircraft) for a in aircraft) else None
    frames = _frames(views, ts)
    steps = scenario.steps
    rec = RunRecord.blank(ts, len(ids), steps, 0.0, initial_command=np.array(
        [c.initial_command(a.state) for c, a in zip(controllers, aircraft)]))
    for k in range(steps):
        t = k * ts
        results = []
        flown = []  # with a plant process: the step before, aircraft by aircraft, as each is needed
        for v in ids:
            if plants is not None and k > 0:
                flown.append(_flown_step(aircraft[v], views[v], (k - 1) * ts, ts, frames))  # the step's own time
            for message in exchange.deliver(k, v):
                tables[v].receive(message)
            state = aircraft[v].state.copy()
            seen, wind = views[v].observe(t, aircraft[v], state)
            if k == 0:  # the command in force before the first step, as the controller takes it from what it sees
                rec.initial_command[v] = controllers[v].initial_command(seen)
            result = controllers[v].step(t, seen, tables[v].fresh(t), wind)
            if plants is not None:  # it flies while the next controllers solve
                plants.begin(v, result.command, ts, frames)
            results.append(result)
            rec.state[k, v] = state
            rec.command[k, v] = result.command
            rec.desired_ne[k, v] = result.desired_ne
            rec.solve_time_ms[k, v] = result.solve_time_s * 1e3
            rec.solver_ok[k, v] = result.ok
            rec.solver_status[k, v] = result.status
            rec.obstacle_avoidance[k, v] = result.avoiding_obstacle
            rec.collision_avoidance[k, v] = result.avoiding_collision
        rec.priority[k] = priority_ranks([r.priority for r in results])
        for v in ids:
            exchange.publish(k, v, controllers[v].prediction_message(t, results[v]))
        if plants is None:
            truth.observe_step(_fly_step(aircraft, np.array([r.command for r in results]), t, ts, views, native))
        elif flown:
            truth.observe_step(np.stack(flown, axis=1))
        if progress is not None:
            errors = np.linalg.norm(rec.state[k, :, :2] - rec.desired_ne[k], axis=1)
            progress(k + 1, steps, {"t_s": t + ts, "max_error_m": float(errors.max())})

    if plants is not None and steps:
        truth.observe_step(np.stack([_flown_step(a, view, (steps - 1) * ts, ts, frames)
                                     for a, view in zip(aircraft, views)], axis=1))
    summary = TruthSummary.from_monitor(truth)
    metrics = compute_metrics(
        rec, summary, scenario=scenario.name, plant=scenario.plant_spec, transport="inprocess", seed=scenario.seed,
        limits=scenario.nmpc.limits, solver_name=scenario.nmpc.solver, wall_time_s=time.perf_counter() - wall_start,
    )
    metrics["weather"] = weather_of(scenario.wind, scenario.sensors)
    return RunResult(rec, metrics, summary)


SENSING_FRAME_S = 0.05
"""With real sensors, the plant flies a step in frames of this length and the sensors sample each (as the bridge's
world does)."""


def _fly_step(aircraft: list, commands: np.ndarray, t_s: float, ts: float, views: list["_VehicleView"],
              native: NativeKinematics | None) -> np.ndarray:
    """Fly one control step, all aircraft together; with real sensors frame by frame, sensing between frames.

    The fine positions, shape (steps + 1, n, 2)."""
    frames = _frames(views, ts)
    if frames == 1:
        return advance_positions_together(aircraft, commands, ts, native)
    pieces = []
    for f in range(frames):
        path = advance_positions_together(aircraft, commands, ts / frames, native)
        pieces.append(path if f == 0 else path[1:])
        if f < frames - 1:
            for a, view in zip(aircraft, views):
                view.sense(t_s + (f + 1) * ts / frames, a.snapshot())
    return np.concatenate(pieces, axis=0)


def _frames(views: list["_VehicleView"], ts: float) -> int:
    """In how many frames a control step is flown: one with ideal sensors, else frames of ``SENSING_FRAME_S``."""
    return 1 if all(view.sensors.params.ideal for view in views) else max(1, int(round(ts / SENSING_FRAME_S)))


def _flown_step(aircraft: RemoteAircraft, view: "_VehicleView", t_s: float, ts: float, frames: int) -> np.ndarray:
    """One aircraft's part of ``_fly_step`` from ``t_s``, for an aircraft a ``PlantProcess`` flies (its step begun in
    ``frames`` frames): its positions, with the sensing between frames (each vehicle's sensors are its own: vehicle
    by vehicle is the same as frame by frame). It waits for the child's answer."""
    flown = aircraft.flown()
    for f, snapshot in enumerate(flown.snapshots[:-1]):
        view.sense(t_s + (f + 1) * ts / frames, snapshot)
    return flown.positions_ne


class _VehicleView:
    """What one vehicle's controller is shown: its sensed state and the autopilot's wind estimate."""

    def __init__(self, sensors: SensorModel) -> None:
        self.sensors = sensors
        self.wind = WindEstimator()
        self.psi: float | None = None

    def sense(self, t_s: float, snapshot):
        """What the autopilot knows at ``t_s`` of the aircraft ``snapshot`` shows (its wind estimate takes in any new
        fix)."""
        sensed = self.sensors.observe(t_s, snapshot)
        self.wind.fuse_fix(sensed.fix)
        return sensed

    def observe(self, t_s: float, aircraft, true_state: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
        """(state as sensed, wind estimate) of ``aircraft`` at ``t_s``."""
        nav = self.sense(t_s, aircraft.snapshot()).snapshot
        ground = (nav.velocity_north_m_s, nav.velocity_east_m_s)
        wind = to_centimetres(self.wind.estimate_ne)
        if self.sensors.params.ideal and wind == (0.0, 0.0):
            self.psi = float(true_state[2])
            return true_state, wind
        psi, v = air_relative(ground, wind)
        psi = psi if self.psi is None else nearest_angle(psi, self.psi)
        self.psi = psi
        return np.array([nav.north_m, nav.east_m, psi, v, nav.roll_rad]), wind
