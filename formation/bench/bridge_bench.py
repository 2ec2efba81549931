"""Benchmarks of the MAVLink bridge, with the clients in another process (as in flight).

1. Lockstep cost: five vehicles, each answered at every control step by a client that sets
   GUIDED and sends a SET_ATTITUDE_TARGET (and, every 10th step, an airspeed command). The
   figure is the bridge's own wall time (telemetry out, commands in; plant stepping and
   waiting excluded) per vehicle per control step.
2. Incoming rate: one endpoint in free run receives SET_ATTITUDE_TARGET at a fixed rate for a
   few seconds; every frame must be decoded and handled, none lost, and the backlog at the end
   must be empty.
"""

from __future__ import annotations

import math
import multiprocessing
import select
import socket
import threading
import time
from pathlib import Path
from typing import TextIO

from formation.run.sitl import SitlOptions, build_world
from formation.scenario import Scenario
from mavlink.attitude import euler_to_quaternion
from mavlink.dialect import GCS_COMPONENT, GCS_SYSTEM, mavlink, new_codec
from mavlink.modes import GUIDED

__all__ = ["bench_lockstep", "bench_incoming", "run_bridge_bench"]


def _lockstep_clients(base_port: int, vehicles: int, until_ms: int) -> None:
    """Answer every boundary of every vehicle until ``until_ms`` (runs in its own process)."""
    codec = new_codec(GCS_SYSTEM, GCS_COMPONENT)
    socks = []
    for i in range(vehicles):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", base_port + 10 * i))
        s.settimeout(10.0)
        socks.append(s)
    parsers = [new_codec(GCS_SYSTEM, GCS_COMPONENT) for _ in range(vehicles)]
    answered = [-1] * vehicles
    guided = [False] * vehicles
    while min(answered) < until_ms:
        ready, _, _ = select.select(socks, [], [], 10.0)
        if not ready:
            return
        for s in ready:
            i = socks.index(s)
            data, sender = s.recvfrom(65535)
            for msg in parsers[i].parse_buffer(data) or []:
                kind = msg.get_type()
                if not guided[i] and kind == "HEARTBEAT":
                    s.sendto(codec.set_mode_encode(i + 1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED).pack(codec),
                             sender)
                    guided[i] = True
                if kind == "ATTITUDE" and msg.time_boot_ms % 500 == 0 and msg.time_boot_ms > answered[i]:
                    answered[i] = msg.time_boot_ms
                    if (answered[i] // 500) % 10 == 0:
                        s.sendto(codec.command_int_encode(i + 1, 1, 0, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, 0, 0,
                                                          mavlink.SPEED_TYPE_AIRSPEED, 150.0, 0, 0, 0, 0, 0).pack(codec),
                                 sender)
                    q = euler_to_quaternion(math.radians(10 * math.sin(answered[i] / 5000.0)), 0, 0)
                    s.sendto(codec.set_attitude_target_encode(answered[i], i + 1, 1, 0b01000111, q, 0, 0, 0, 0)
                             .pack(codec), sender)


def _run_world(world, until_s: float, clients, limit_s: float = 300.0) -> None:
    """Run to ``until_s``; give up if the client process dies before the start, or after ``limit_s``."""
    deadline = time.perf_counter() + limit_s
    world.run(lambda: time.perf_counter() > deadline or (not world.started and not clients.is_alive()),
              until_s=until_s)


def bench_lockstep(scenario: Scenario, out_dir: Path, base_port: int, simulated_s: float = 60.0) -> dict:
    """Five vehicles answered at every boundary by a client process: the bridge's own cost per vehicle and step."""
    clients = multiprocessing.get_context("spawn").Process(
        target=_lockstep_clients, args=(base_port, scenario.vehicles, int(simulated_s * 1000)), daemon=True)
    clients.start()
    time.sleep(1.0)  # the clients' sockets are bound before the first heartbeat goes out
    world = build_world(scenario, SitlOptions(out_dir=out_dir, base_port=base_port,
                                              start_when_guided=scenario.vehicles))
    wall = time.perf_counter()
    try:
        _run_world(world, simulated_s, clients)
    finally:
        wall = time.perf_counter() - wall
        world.close()
        clients.join(timeout=10)
        if clients.is_alive():
            clients.terminate()
    per = world.stats.control_steps * len(world.aircraft)
    return {
        "vehicles": len(world.aircraft), "control_steps": world.stats.control_steps, "wall_s": wall,
        "bridge_ms_per_vehicle_step": world.stats.bridge_s / per * 1e3,
        "plant_ms_per_vehicle_step": world.stats.plant_s / per * 1e3,
        "missed_deadlines": sum(world.stats.missed_deadlines),
        "frames_out": sum(e.counters.frames_out for e in world.endpoints),
        "frames_in": sum(e.counters.frames_in for e in world.endpoints),
    }


def _sender(port: int, rate_hz: float, seconds: float, ready) -> None:
    codec = new_codec(GCS_SYSTEM, GCS_COMPONENT)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ready.wait(10)
    start = time.perf_counter()
    n = int(rate_hz * seconds)
    for k in range(n):
        due = start + k / rate_hz
        while (now := time.perf_counter()) < due:
            time.sleep(min(0.001, due - now))
        q = euler_to_quaternion(0.1, 0, 0)
        s.sendto(codec.set_attitude_target_encode(k, 1, 1, 0b01000111, q, 0, 0, 0, 0).pack(codec), ("127.0.0.1", port))


def bench_incoming(scenario: Scenario, out_dir: Path, base_port: int, rate_hz: float = 2000.0,
                   seconds: float = 5.0) -> dict:
    """SET_ATTITUDE_TARGET at ``rate_hz`` into one free-running endpoint: handled, lost, left queued."""
    world = build_world(scenario, SitlOptions(out_dir=out_dir, base_port=base_port, lockstep=False, speedup=1.0))
    endpoint = world.endpoints[0]
    endpoint.plane.mode = GUIDED
    ctx = multiprocessing.get_context("spawn")
    ready = ctx.Event()
    sender = ctx.Process(target=_sender, args=(endpoint.local_port, rate_hz, seconds, ready), daemon=True)
    sender.start()
    time.sleep(1.0)
    stop = threading.Event()
    ready.set()
    wall = time.perf_counter()
    thread = threading.Thread(target=world.run, args=(stop.is_set,), daemon=True)
    thread.start()
    sender.join(timeout=seconds + 30)
    time.sleep(0.5)  # whatever is still queued gets its chance
    stop.set()
    thread.join(timeout=10)
    wall = time.perf_counter() - wall
    try:
        backlog = len(endpoint.sock.recv(65535, socket.MSG_DONTWAIT))
    except BlockingIOError:
        backlog = 0
    world.close()
    sent = int(rate_hz * seconds)
    return {"rate_hz": rate_hz, "sent": sent, "handled": endpoint.counters.frames_in, "backlog_bytes": backlog,
            "bad_data": endpoint.counters.bad_data, "simulated_s": world.time_s, "wall_s": wall,
            "bridge_s": world.stats.bridge_s}


def run_bridge_bench(scenario: Scenario, out_dir: Path, base_port: int, stream: TextIO) -> dict:
    """Both bridge benchmarks on ``scenario``, printed to ``stream``; returns their figures."""
    print(f"MAVLink bridge, {scenario.name} with {scenario.plant_spec}:", file=stream, flush=True)
    lock = bench_lockstep(scenario, out_dir / "lockstep", base_port)
    print(f"  lockstep, {lock['vehicles']} vehicles answered by a client process, {lock['control_steps']} control "
          f"steps in {lock['wall_s']:.2f} s wall: bridge {lock['bridge_ms_per_vehicle_step']:.3f} ms per vehicle per "
          f"step (plant {lock['plant_ms_per_vehicle_step']:.3f} ms), {lock['frames_out']} frames out, "
          f"{lock['frames_in']} in, missed deadlines {lock['missed_deadlines']}", file=stream, flush=True)
    inc = bench_incoming(scenario, out_dir / "incoming", base_port)
    print(f"  incoming: {inc['sent']} SET_ATTITUDE_TARGET at {inc['rate_hz']:.0f}/s to one endpoint: "
          f"{inc['handled']} handled, {inc['backlog_bytes']} bytes left queued, {inc['bad_data']} bad; "
          f"bridge busy {inc['bridge_s']:.2f} s of {inc['wall_s']:.2f} s wall", file=stream, flush=True)
    return {"lockstep": lock, "incoming": inc}
