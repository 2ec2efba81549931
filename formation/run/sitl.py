"""``formation sitl``: every aircraft of a scenario behind its own MAVLink endpoint.

Vehicle i (system id i + 1) sends to udp:127.0.0.1:(base_port + 10 i), ArduPilot's
multi-vehicle output scheme, from an ephemeral port of its own; a client listens there
and answers to where the frames came from. Each vehicle's traffic, both ways, goes to
``<out>/vehicle<i+1>.tlog``.
"""

from __future__ import annotations

import json
import math
import signal
import socket
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TextIO

from bridge.endpoint import UdpEndpoint
from bridge.tunables import tunables_for, tunables_in_child
from bridge.vehicle import SimulatedPlane, VehicleLimits
from bridge.world import World, WorldSettings
from formation.results.truth import TruthSummary
from formation.run.plants import build_aircraft, scenario_airframe, sensor_seed
from formation.scenario import KINEMATIC, Scenario, initial_states
from mavlink.dialect import AUTOPILOT_COMPONENT, new_codec
from mavlink.signing import enable_signing
from mission.geodetic import ALTITUDE_RANGE_M
from sim.kinematic_plant import KinematicAircraft
from sim.native_kinematics import NativeKinematics
from sim.plant_process import PlantProcess
from sim.sensors import SensorModel
from sim.truth import TruthMonitor

__all__ = ["SitlOptions", "build_world", "run_sitl", "vehicle_limits", "truth_summary"]

DEFAULT_BASE_PORT = 14550
"""Vehicle i sends to udp:127.0.0.1:(DEFAULT_BASE_PORT + 10 i) unless told otherwise."""


@dataclass(frozen=True)
class SitlOptions:
    """How ``formation sitl`` serves a scenario: ports, lockstep or free run, deadlines, signing, where to write."""

    out_dir: Path
    base_port: int = DEFAULT_BASE_PORT
    lockstep: bool = True
    speedup: float = 1.0
    deadline_s: float = 2.0
    start_when_guided: int = 1
    guided_timeout_s: float = 3.0
    signing_key: bytes | None = None
    frame_s: float = 0.05
    truth_path: Path | None = None
    """Where to write what was flown (separations, incursions, deadlines) when the world stops."""
    tcp_base_port: int | None = None
    """Vehicle i also serves TCP on tcp_base_port + 10 i (ArduPilot SITL's SERIAL0: 5760); None: no TCP."""
    out_host: str = "127.0.0.1"
    """Where the vehicles send their UDP output (ArduPilot SITL's ``--out udp:HOST:PORT``): the agents' host."""
    bind_host: str = "127.0.0.1"
    """The address the vehicles' UDP sockets and TCP servers are bound to (``0.0.0.0``: every interface)."""
    plant_process: bool = True
    """In lockstep, JSBSim aircraft fly in a child process (``sim.plant_process``) where a core is free for it: the
    next aircraft flies there while the world sends the last one's telemetry. The same flight either way."""

    def __post_init__(self) -> None:
        if not 1024 <= self.base_port <= 65535 - 100:
            raise ValueError(f"base port must be in 1024..65435, got {self.base_port}")
        if self.tcp_base_port is not None and not 1024 <= self.tcp_base_port <= 65535 - 100:
            raise ValueError(f"tcp base port must be in 1024..65435, got {self.tcp_base_port}")
        for name in ("out_host", "bind_host"):
            try:
                socket.inet_aton(getattr(self, name))
            except OSError:
                raise ValueError(f"{name.replace('_', '-')} must be an IPv4 address, got {getattr(self, name)!r}") from None


def vehicle_limits(scenario: Scenario) -> VehicleLimits:
    """The hard limits of a vehicle: its airframe's envelope (JSBSim) or the scenario's command bounds."""
    limits = scenario.nmpc.limits
    if scenario.plant_spec == KINEMATIC:
        return VehicleLimits(limits.speed_min_m_s, limits.speed_max_m_s, math.degrees(limits.roll_max_rad),
                             *ALTITUDE_RANGE_M)
    a = scenario_airframe(scenario)
    return VehicleLimits(a.airspeed_min_m_s, a.airspeed_max_m_s, a.roll_max_deg, a.altitude_min_m, a.altitude_max_m)


def build_world(scenario: Scenario, options: SitlOptions) -> World:
    """The aircraft of ``scenario`` (its seed's start), each behind a bound UDP endpoint."""
    settings = WorldSettings(control_period_s=scenario.nmpc.sample_time_s, frame_s=options.frame_s,
                             lockstep=options.lockstep, speedup=options.speedup, deadline_s=options.deadline_s,
                             start_when_guided=options.start_when_guided)  # refused before any socket or file
    x0 = initial_states(scenario, scenario.seed)
    plants = None
    if options.lockstep and options.plant_process and scenario.plant_spec != KINEMATIC and PlantProcess.worthwhile():
        plants = PlantProcess(partial(build_aircraft, scenario, x0), settings_of=tunables_for)
        aircraft = plants.aircraft
    else:
        aircraft = build_aircraft(scenario, x0)
    native = NativeKinematics.load() if any(isinstance(a, KinematicAircraft) for a in aircraft) else None  # no socket yet
    hard = vehicle_limits(scenario)
    limits = scenario.nmpc.limits
    endpoints = []
    try:
        for i, a in enumerate(aircraft):
            codec = new_codec(i + 1, AUTOPILOT_COMPONENT)
            if options.signing_key is not None:
                enable_signing(codec, options.signing_key)
            plane = SimulatedPlane(i + 1, codec, scenario.origin, hard, a.snapshot(),
                                   guided_timeout_s=options.guided_timeout_s,
                                   tunables=tunables_for(a) if plants is None else tunables_in_child(plants, i),
                                   sensors=SensorModel(scenario.sensors, sensor_seed(scenario, i)),
                                   airspeed_range_m_s=(max(hard.airspeed_min_m_s, limits.speed_min_m_s),
                                                       min(hard.airspeed_max_m_s, limits.speed_max_m_s)))
            endpoints.append(UdpEndpoint(plane, client_port=options.base_port + 10 * i, host=options.out_host,
                                         bind_host=options.bind_host,
                                         tlog_path=options.out_dir / f"vehicle{i + 1}.tlog",
                                         signing_key=options.signing_key,
                                         tcp_port=None if options.tcp_base_port is None else options.tcp_base_port + 10 * i))
    except BaseException:
        for e in endpoints:
            e.close()
        if plants is not None:
            plants.close()
        raise
    truth = TruthMonitor(len(aircraft), scenario.obstacles, 2 * scenario.nmpc.safety.collision_radius_m)
    return World(aircraft, endpoints, settings, truth=truth, native=native, plants=plants)


def truth_summary(world: World) -> dict:
    """What the world flew and how its links did, as JSON-ready values (None for an infinite distance)."""
    truth = TruthSummary.from_monitor(world.truth, world.stats.missed_deadlines)
    return {
        "sim_time_s": world.time_s, "control_steps": world.stats.control_steps, **truth.to_json(),
        "links": [{"system_id": e.plane.system_id, "frames_in": e.counters.frames_in, "frames_out": e.counters.frames_out,
                   "bad_data": e.counters.bad_data, "refused": dict(e.counters.refused),
                   "datagrams_dropped": e.counters.datagrams_dropped, "capped_passes": e.counters.capped_passes,
                   "nacked_commands": e.plane.counters.nacked_commands} for e in world.endpoints],
    }


def _weather_words(scenario: Scenario) -> str:
    """", wind 10 m/s from 270 deg, moderate turbulence, GPS 5 Hz 200 ms" and the like ("" for still air, ideal sensors)."""
    w, g = scenario.wind, scenario.sensors
    words = []
    if w.speed_m_s:
        words.append(f"wind {w.speed_m_s:g} m/s from {w.from_deg:g} deg")
    if w.gust_m_s:
        words.append(f"gusts {w.gust_m_s:g} m/s every {w.gust_period_s:g} s")
    if w.turbulence != "none":
        words.append(f"{w.turbulence} turbulence")
    if not g.ideal:
        words.append(f"GPS {g.gps_rate_hz:g} Hz {g.gps_lag_s * 1000:g} ms late, noise {g.gps_noise_m:g} m")
    return "".join(f", {x}" for x in words)


def run_sitl(scenario: Scenario, options: SitlOptions, stream: TextIO, until_s: float | None = None) -> World:
    """Serve ``scenario`` until SIGINT/SIGTERM (or simulated ``until_s``); returns the stopped world."""
    world = build_world(scenario, options)
    stop = {"now": False}

    def request_stop(signum, _frame) -> None:
        stop["now"] = True

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        mode = "lockstep" if options.lockstep else f"free run x{options.speedup:g}"
        print(f"sitl {scenario.name}: {len(world.aircraft)} vehicles, plant {scenario.plant_spec}, {mode}, "
              f"signing {'on' if options.signing_key else 'off'}{_weather_words(scenario)}", file=stream, flush=True)
        for e in world.endpoints:
            tcp = f", tcp:{options.bind_host}:{e.tcp.port}" if e.tcp is not None else ""
            print(f"vehicle {e.plane.system_id}: {e.address} sysid {e.plane.system_id} "
                  f"(sent from udp:{options.bind_host}:{e.local_port}){tcp}, tlog {e.tlog.path}", file=stream, flush=True)
        print("ready", file=stream, flush=True)
        world.run(lambda: stop["now"], until_s)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        world.close()
        if options.truth_path is not None:
            options.truth_path.parent.mkdir(parents=True, exist_ok=True)
            options.truth_path.write_text(json.dumps(truth_summary(world), indent=2) + "\n", encoding="utf-8")
    print(f"stopped at t = {world.time_s:.2f} s after {world.stats.control_steps} control steps; "
          f"missed deadlines {world.stats.missed_deadlines}", file=stream, flush=True)
    stats = world.stats
    print(f"bridge time: plants {stats.plant_s:.2f} s, telemetry and commands {stats.bridge_s:.2f} s (wall)",
          file=stream, flush=True)
    if not options.lockstep:
        timeouts = sum(e.plane.counters.guided_timeouts for e in world.endpoints)
        print(f"free run: at most {world.stats.behind_max_s:.2f} s (simulated) behind the clock, {world.stats.frames_late} "
              f"frames flown late; {timeouts} GUIDED timeouts", file=stream, flush=True)
    return world
