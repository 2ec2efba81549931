"""The simulated world behind the endpoints: every aircraft, one clock, lockstep or free run.

The world advances in frames (``frame_s``, 50 ms by default: the finest telemetry period)
and publishes after each frame the telemetry each vehicle has due. Every ``time_boot_ms``
is simulated time.

**Lockstep** (the default for tests and batch runs). The world stops at every control
boundary t_k = k Ts. There it publishes each vehicle's state (GLOBAL_POSITION_INT, ATTITUDE
and VFR_HUD are always sent at a boundary, whatever their rate), and waits. It advances to
t_k+1 only when every vehicle in GUIDED has sent a SET_ATTITUDE_TARGET whose
``time_boot_ms`` equals t_k in ms: the answer to the state it was computed from. Commands
sent before that message (airspeed, altitude) apply to the same step. A vehicle that has not
answered ``deadline_s`` of wall time after the boundary counts one ``missed_deadlines`` and
keeps its last command; the world goes on. Nothing comes in within a period, so each vehicle
sends its period's frames at the boundary, gathered into datagrams, and aircraft that advance
alone (JSBSim) fly the period one after the other, each agent starting on its state while the
next aircraft flies (``step_period``).

In both modes the world holds t = 0 until ``start_when_guided`` vehicles are in GUIDED,
sending heartbeats meanwhile, at 20 Hz rather than ArduPlane's 1 Hz: an agent listening
(``udpin:``) finds its vehicle by its heartbeat. At 1 Hz five agents took 2.0 s to be flying
after the bridge was ready, at 5 Hz 1.0-1.2 s; forked from the launcher they waited for the
next 5 Hz beat, 0.21-0.43 s (median 0.42 of 7 runs), and at 20 Hz 0.10-0.37 s (median 0.22).
The state at t = 0 goes with every 4th heartbeat (5 Hz) to the vehicles not yet in GUIDED.

**Free run** (``speedup`` X): simulated time follows the wall clock times X. At each control
boundary, a GUIDED vehicle that never answered the previous boundary counts a missed
deadline. A world that fell behind the clock (its process starved of CPU by the agents it
flies) flies the frames it owes one after the other, and reads what came in before each:
catching up 4 s of flight without reading (50 agents at ``--speedup 4`` on 2 cores), every
vehicle's GUIDED override lapsed after GUID_TIMEOUT though its agent had answered, all 50
loitered at once, and aircraft collided. ``WorldStats`` keeps how far behind it fell.
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from bridge.endpoint import UdpEndpoint
from bridge.streams import streamed_on
from bridge.telemetry import encode_traffic
from mavlink.dialect import mavlink
from sim.fleet import advance_positions_together, integrated_together
from sim.native_kinematics import NativeKinematics
from sim.plant import Plant
from sim.plant_process import PlantProcess
from sim.truth import TruthMonitor

__all__ = ["WorldSettings", "WorldStats", "World"]

_WAITING_HEARTBEAT_S = 0.05
"""Heartbeat period while the world holds t = 0 (see the module's doc)."""
_WAITING_STATE_S = 0.2
"""Period of the held state at t = 0, sent again with every 4th of those heartbeats."""
_BOUNDARY_STATE = (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_ATTITUDE,
                   mavlink.MAVLINK_MSG_ID_VFR_HUD)


@dataclass(frozen=True)
class WorldSettings:
    """How the world advances: control period, frame, lockstep or free run, deadline, start condition."""

    control_period_s: float = 0.5
    frame_s: float = 0.05
    lockstep: bool = True
    speedup: float = 1.0
    deadline_s: float = 2.0
    """Lockstep: wall seconds a GUIDED vehicle has to answer a boundary."""
    start_when_guided: int = 1

    def __post_init__(self) -> None:
        for name in ("control_period_s", "frame_s", "speedup", "deadline_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"WorldSettings.{name} must be > 0, got {value!r}")
        ratio = self.control_period_s / self.frame_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"WorldSettings: frame_s = {self.frame_s} must divide control_period_s = "
                             f"{self.control_period_s}")
        if self.start_when_guided < 0:
            raise ValueError(f"WorldSettings.start_when_guided must be >= 0, got {self.start_when_guided}")

    @property
    def frames_per_period(self) -> int:
        """Frames in one control period."""
        return int(round(self.control_period_s / self.frame_s))


@dataclass
class WorldStats:
    """What the world did: control steps flown, deadlines missed per vehicle, where the wall time went."""

    control_steps: int = 0
    missed_deadlines: list = field(default_factory=list)
    plant_s: float = 0.0
    """Wall time spent stepping the plants."""
    bridge_s: float = 0.0
    """Wall time spent in telemetry out and commands in (everything but the plants and waiting)."""
    behind_max_s: float = 0.0
    """Free run: the most simulated time the world was behind the wall clock (times the speedup) before it caught
    up (a world starved of CPU flies the frames it owes one after the other). Sampled before each pass: a world on
    the clock shows up to a frame."""
    frames_late: int = 0
    """Free run: frames flown more than a frame after their wall time."""


class World:
    """Aircraft ``i`` (a ``sim.plant.Plant``) flies behind ``endpoints[i]``.

    With ``truth``, every control step's fine positions (all frames) go to the truth monitor.
    """

    def __init__(self, aircraft: Sequence[Plant], endpoints: Sequence[UdpEndpoint], settings: WorldSettings,
                 clock: Callable[[], float] = time.monotonic, truth: TruthMonitor | None = None,
                 native: NativeKinematics | None = None, plants: PlantProcess | None = None) -> None:
        """``native``: the kinematic plant's compiled integrator (``sim.native_kinematics``; the same numbers);
        ``plants``: the child process that flies ``aircraft`` (its ``RemoteAircraft``), closed by ``close``."""
        if len(aircraft) != len(endpoints) or not aircraft:
            raise ValueError("need one endpoint per aircraft, and at least one aircraft")
        self.aircraft = aircraft
        self.endpoints = endpoints
        self.settings = settings
        self.clock = clock
        self.truth = truth
        self.native = native
        self.plants = plants
        self._step_paths: list[np.ndarray] = []
        self.frame_index = 0
        self.stats = WorldStats(missed_deadlines=[0] * len(aircraft))
        self.started = settings.start_when_guided == 0

    @property
    def time_s(self) -> float:
        """Simulated time now."""
        return self.frame_index * self.settings.frame_s

    @property
    def boundary_ms(self) -> int:
        """Simulated time now in whole ms: the ``time_boot_ms`` a vehicle answers at a boundary."""
        return int(round(self.time_s * 1000.0))

    # ------------------------------------------------------------ pieces
    def poll(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` for datagrams and handle them all; returns frames decoded."""
        try:
            ready, _, _ = select.select(self.endpoints, [], [], max(0.0, timeout_s))
        except InterruptedError:
            ready = []
        busy = time.perf_counter()
        decoded = sum(e.receive(self.time_s) for e in ready) + sum(e.receive_tcp(self.time_s) for e in self.endpoints)
        self.stats.bridge_s += time.perf_counter() - busy
        return decoded

    def publish(self, boundary: bool, sense_again: bool = True) -> list:
        """Send every vehicle's due telemetry (at a ``boundary``, its state whatever the rates), every vehicle's before
        any vehicle's ADS-B reports (at 100 aircraft asking, made vehicle by vehicle, the last state waited for 9,900
        report frames); returns the aircraft's snapshots it was made of. ``sense_again``: as
        ``SimulatedPlane.telemetry_by_channel``'s."""
        busy = time.perf_counter()
        t = self.time_s
        snapshots = [a.snapshot() for a in self.aircraft]
        reports: dict = {}  # origin -> every aircraft's ADSB_VEHICLE, made once (for the vehicles that stream it)
        traffic: list = []  # (endpoint, its reports due): sent once every vehicle has its state
        for i, e in enumerate(self.endpoints):
            channels = e.channels
            if streamed_on(e.plane.channel_streams, mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, channels):  # only when asked for
                made = reports.get(e.plane.origin)
                if made is None:
                    made = reports[e.plane.origin] = encode_traffic(list(enumerate(snapshots, 1)), e.plane.origin)
                e.plane.traffic = made[:i] + made[i + 1:]
            due: list = []
            e.send_streamed(e.plane.telemetry_by_channel(t, snapshots[i], _BOUNDARY_STATE if boundary else (),
                                                         channels, sense_again, due), t)
            if due:
                traffic.append((e, due))
        for e, due in traffic:
            e.send_streamed(due, t)
        self.stats.bridge_s += time.perf_counter() - busy
        return snapshots

    def _repeat_held_state(self) -> None:
        """Send the state at t = 0 again, as it was sensed (no new sensor sample, no new estimate: the hold lasts
        as long as the agents take to start, and a run must not depend on how long that was), to every vehicle
        not in GUIDED yet.

        A vehicle in GUIDED gets heartbeats only until the world starts, so that its agent takes its first step
        on the start's t = 0, when every agent is up. An agent that stepped on the held state published its first
        prediction while the last agents' neighbour ports were not yet bound: lost for them, and a lockstep run
        depended on how the start went (arrow20 at 20 over MAVLink: the neighbours heard at t = 0.5 differed
        between two runs)."""
        t = self.time_s
        for e in self.endpoints:
            if not e.plane.guided:
                e.send_streamed(e.plane.sensed_again(_BOUNDARY_STATE, e.channels), t)

    def heartbeats(self) -> None:
        """Send every vehicle's HEARTBEAT, with whatever it has queued."""
        t = self.time_s
        for e in self.endpoints:
            e.send([e.plane.heartbeat()] + e.plane.take_outbox(), t)

    def step_frame(self, snapshots: list | None = None) -> list:
        """Fly every aircraft one frame under its vehicle's command, then publish; returns the aircraft's snapshots
        after it. ``snapshots``: the aircraft's now, if the caller has them (read again otherwise)."""
        s = self.settings
        t = self.time_s
        busy = time.perf_counter()
        if snapshots is None:
            snapshots = [a.snapshot() for a in self.aircraft]
        commands = [e.plane.flight_command(t, snap) for snap, e in zip(snapshots, self.endpoints)]
        plant_start = time.perf_counter()
        self.stats.bridge_s += plant_start - busy
        for a, (_, _, altitude) in zip(self.aircraft, commands):
            a.set_altitude(altitude)
        frame = advance_positions_together(self.aircraft, np.array([c[:2] for c in commands]), s.frame_s, self.native)
        self.stats.plant_s += time.perf_counter() - plant_start
        if self.truth is not None:
            self._step_paths.append(frame if not self._step_paths else frame[1:])
        self.frame_index += 1
        boundary = self.frame_index % s.frames_per_period == 0
        if boundary:
            self.stats.control_steps += 1
            if self.truth is not None:
                self.truth.observe_step(np.concatenate(self._step_paths, axis=0))
                self._step_paths.clear()
        return self.publish(boundary)

    def step_period(self) -> None:
        """Fly one control period (lockstep: from one boundary to the next, no command comes in between).

        Each endpoint holds what it sends until its vehicle reaches the boundary, and then sends
        the period's frames in as few datagrams as they fill. Aircraft that advance alone (JSBSim:
        ``sim.fleet.integrated_together`` is false) fly the period one after the other, each
        vehicle's boundary sent as soon as it is flown: its agent computes while the next aircraft
        flies. That is the same flight as frame by frame, vehicle by vehicle, since nothing
        passes between vehicles within a period; except traffic, so the period goes frame by frame
        while any vehicle streams ADSB_VEHICLE.
        """
        for e in self.endpoints:
            e.hold()
        if integrated_together(self.aircraft, self.native) or any(
                streamed_on(e.plane.channel_streams, mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, e.channels)
                for e in self.endpoints):
            snapshots = None
            for _ in range(self.settings.frames_per_period):
                snapshots = self.step_frame(snapshots)
        else:
            self._fly_period_one_by_one()
        for e in self.endpoints:
            e.flush()

    def _fly_period_one_by_one(self) -> None:
        """``step_period`` for aircraft that advance alone: each flies the whole period, then its boundary is sent.

        With a plant process (``plants``), every aircraft whose vehicle's command holds over the period
        (``SimulatedPlane.steady_until_s``) is begun there at once, and each one's frames are sent as its answer
        comes, while the child flies the next; the others fly frame by frame. The same calls on the same aircraft,
        the same commands and telemetry: ``flight_command`` is asked at every frame, and a command that changed
        within a steady period would be an error."""
        s = self.settings
        first, frames = self.frame_index, s.frames_per_period
        last_frame_s = (first + frames - 1) * s.frame_s  # the last frame's command time, as the loop below computes it
        busy = time.perf_counter()
        starts = []
        for a, e in zip(self.aircraft, self.endpoints):
            snapshot = a.snapshot()
            command = e.plane.flight_command(first * s.frame_s, snapshot)
            steady = self.plants is not None and not last_frame_s > e.plane.steady_until_s()  # no GUIDED timeout in it
            if steady:
                a.set_altitude(command[2])
                a.begin(np.array(command[:2]), frames * s.frame_s, frames)
            starts.append((snapshot, command, steady))
        self.stats.bridge_s += time.perf_counter() - busy
        paths = []
        for a, e, (snapshot, command, steady) in zip(self.aircraft, self.endpoints, starts):
            wait = time.perf_counter()
            plane = e.plane
            flown = a.flown() if steady else None
            busy = time.perf_counter()
            frames_plant_s = 0.0  # flying frame by frame
            path = []
            for k in range(frames):
                now = (first + k) * s.frame_s
                if k > 0:
                    again = plane.flight_command(now, snapshot)
                    if steady and again != command:
                        raise RuntimeError(f"vehicle {plane.system_id}: its command changed within a steady period "
                                           f"at t = {now:.2f} s ({command} -> {again})")
                    command = again
                if steady:
                    snapshot = flown.snapshots[k]
                else:
                    plant_start = time.perf_counter()
                    a.set_altitude(command[2])
                    frame = a.advance_positions(np.array(command[:2]), s.frame_s)
                    path.append(frame if not path else frame[1:])
                    frames_plant_s += time.perf_counter() - plant_start
                    snapshot = a.snapshot()
                t = (first + k + 1) * s.frame_s
                e.send_streamed(plane.telemetry_by_channel(t, snapshot, _BOUNDARY_STATE if k == frames - 1 else (),
                                                           e.channels), t)
            e.flush()
            paths.append(flown.positions_ne if steady else np.concatenate(path, axis=0))
            self.stats.plant_s += (busy - wait) + frames_plant_s
            self.stats.bridge_s += time.perf_counter() - busy - frames_plant_s
        self.frame_index = first + frames
        self.stats.control_steps += 1
        if self.truth is not None:
            self.truth.observe_step(np.stack(paths, axis=1))

    def close(self) -> None:
        """Close every endpoint, and stop the plant process if there is one."""
        for e in self.endpoints:
            e.close()
        if self.plants is not None:
            self.plants.close()

    def guided(self) -> list[int]:
        """The vehicles in GUIDED."""
        return [i for i, e in enumerate(self.endpoints) if e.plane.guided]

    def waiting_for(self) -> list[int]:
        """GUIDED vehicles that have not answered the current boundary (those whose controller fell silent past
        GUID_TIMEOUT, and which loiter by now, are not waited for: a dead agent does not stall the world)."""
        ms = self.boundary_ms
        return [i for i in self.guided()
                if self.endpoints[i].plane.answered_ms != ms and not self.endpoints[i].plane.abandoned]

    def _reached(self, until_s: float | None) -> bool:
        return until_s is not None and self.time_s >= until_s - 1e-9

    # ------------------------------------------------------------ loops
    def run(self, should_stop: Callable[[], bool], until_s: float | None = None) -> None:
        """Run until ``should_stop()`` or simulated ``until_s``."""
        if self.settings.lockstep:
            self._run_lockstep(should_stop, until_s)
        else:
            self._run_free(should_stop, until_s)

    def _wait_for_start(self, should_stop) -> bool:
        """Hold simulated time at 0, with 20 Hz heartbeats and the state at t = 0 at 5 Hz, until ``start_when_guided``
        vehicles are in GUIDED.

        The state goes out with the heartbeats to the vehicles not yet in GUIDED, as a vehicle standing
        still streams it (``_repeat_held_state``; those in GUIDED wait for the start, and their agents wait
        for the first state as long as for a heartbeat: 100 agents on 2 cores took 35 s to start, and with
        the 3 s telemetry timeout the first ones gave up). It is the state sensed when the hold began, sent
        again: sampling the sensors again would make a run with noisy sensors depend on how long its agents
        took to start. So is the boundary published at the start, which repeats what was sensed then
        (sampled anew, a run with noisy sensors flew differently from one run to the next: an agent kept a
        held state while it switched to GUIDED, and paired it with the start's).
        """
        self.publish(boundary=True)
        last_beat = last_state = self.clock()
        while not self.started:
            if should_stop():
                return False
            self.poll(_WAITING_HEARTBEAT_S)
            if self.clock() - last_beat >= _WAITING_HEARTBEAT_S:
                self.heartbeats()
                last_beat = self.clock()
                if last_beat - last_state >= _WAITING_STATE_S - 1e-9:
                    self._repeat_held_state()
                    last_state = last_beat
            if len(self.guided()) >= self.settings.start_when_guided:
                self.started = True
                self.publish(boundary=True, sense_again=False)
        return True

    def _run_lockstep(self, should_stop, until_s) -> None:
        s = self.settings
        if not self._wait_for_start(should_stop):
            return
        boundary_wall = self.clock()
        while not should_stop():
            if self._reached(until_s):
                return
            waiting = self.waiting_for()
            if waiting:
                left = s.deadline_s - (self.clock() - boundary_wall)
                if left > 0:
                    self.poll(min(left, 0.05))
                    continue
                for i in waiting:
                    self.stats.missed_deadlines[i] += 1
            self.step_period()
            boundary_wall = self.clock()
            self.poll(0.0)

    def _run_free(self, should_stop, until_s) -> None:
        s = self.settings
        if not self._wait_for_start(should_stop):
            return
        wall0 = self.clock()
        previous_boundary_ms, guided_then = 0, set(self.guided())
        snapshots = None  # the aircraft's after the last frame: only a frame moves them (commands move the vehicles)
        while not should_stop():
            if self._reached(until_s):
                return
            target = s.speedup * (self.clock() - wall0)
            self.stats.behind_max_s = max(self.stats.behind_max_s, target - self.time_s)
            first = True
            while self.time_s + s.frame_s <= target + 1e-9:
                if not first:  # behind: what came in meanwhile is flown from this frame on (see the module's doc)
                    self.poll(0.0)
                    self.stats.frames_late += 1
                first = False
                snapshots = self.step_frame(snapshots)
                if self.frame_index % s.frames_per_period == 0:
                    for i in guided_then & set(self.guided()):  # in GUIDED since the previous boundary
                        answered = self.endpoints[i].plane.answered_ms
                        if self.endpoints[i].plane.abandoned:
                            continue
                        if answered is None or answered < previous_boundary_ms:
                            self.stats.missed_deadlines[i] += 1
                    previous_boundary_ms, guided_then = self.boundary_ms, set(self.guided())
                if self._reached(until_s):
                    return
            next_frame_wall = wall0 + (self.time_s + s.frame_s) / s.speedup
            self.poll(max(0.0, min(0.05, next_frame_wall - self.clock())))
