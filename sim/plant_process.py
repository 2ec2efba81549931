"""Aircraft flown in a child process, so that the plant steps while the caller computes.

JSBSim holds the GIL while it steps, and stepping five A-4s through paper_arrow took 1.2 of
the 2.8 s of its flight in one process: the controllers and JSBSim took turns on one core of
two. ``PlantProcess`` forks a child that builds the aircraft and flies each one on request;
``begin`` hands it an aircraft's command and returns at once, and the aircraft's state and
snapshots are waited for only when next read (``RemoteAircraft``). A runner that begins each
aircraft's step as soon as its controller has its command flies it meanwhile the other
controllers solve.

The bridge's lockstep world uses it too (``bridge.world``): it begins every aircraft's period at
once and sends each vehicle's frames as its answer comes, while the child flies the next. The
settings a caller may change in flight (the bridge's tunable parameters: inner-loop gains, the
simulated wind) live with the aircraft in the child and are written there (``write_setting``),
in order with the steps.

The child makes the same calls on the same aircraft as a caller flying them itself
(``advance_positions`` once for the step, or once a frame), and sends back the floats
they give: the same numbers, bit for bit. Each aircraft's requests are answered in order.
Requests and answers go as packed float64 (pickling them cost 110 us an aircraft-step of the
caller's time, a twentieth of paper_arrow's flight).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import struct
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sim.plant import Plant
from sim.snapshot import AircraftSnapshot

__all__ = ["PlantProcess", "RemoteAircraft", "PlantProcessError"]


class PlantProcessError(RuntimeError):
    """The child failed (its traceback in the message) or died."""


_REQUEST = struct.Struct("<iidddd")
"""aircraft, frames, duration_s, airspeed command, roll command, altitude command (NaN: as it was)."""
_FLY, _SET = b"F", b"S"
"""The first byte of a request: fly (``_REQUEST``), or write a setting (pickled aircraft, name, value; no answer)."""
_MOST_PENDING = 32
"""Requests sent and not answered, at most: the pipe holds about 49 answers of a 0.5 s step at 120 Hz."""
_FLOWN, _FAILED, _DESCRIBED = b"F", b"E", b"D"
"""The first byte of an answer: the floats of a step (``_packed``), a pickled ``PlantProcessError``, or the pickled
description of the aircraft built (the first answer)."""


@dataclass(frozen=True)
class _Flown:
    """The child's answer to one request: the positions of the step, and the aircraft after each of its frames."""

    positions_ne: np.ndarray
    """(fine steps + 1, 2): (north, east) from the start of the step (the first row) to its end."""
    snapshots: tuple[AircraftSnapshot, ...]
    """After each frame: the last one is the aircraft at the end of the step."""
    state: np.ndarray
    altitude_m: float


def _packed(positions_ne: np.ndarray, snapshots: list[AircraftSnapshot], state: np.ndarray, altitude_m: float) -> bytes:
    """A step's answer as float64: the state (5), the altitude, each snapshot's fields, then the positions."""
    head = [*state.tolist(), altitude_m]
    for snapshot in snapshots:
        head.extend(snapshot)  # a named tuple: its fields in order
    return _FLOWN + np.concatenate([np.array(head, dtype=float), positions_ne.ravel()]).tobytes()


def _unpacked(answer: bytes, frames: int) -> _Flown:
    """``_packed``'s answer of a step of ``frames`` frames."""
    values = np.frombuffer(answer, dtype=float, offset=1)
    n = len(AircraftSnapshot._fields)
    head = values[: 6 + n * frames].tolist()
    snapshots = tuple(AircraftSnapshot(*head[6 + n * f: 6 + n * (f + 1)]) for f in range(frames))
    return _Flown(values[6 + n * frames:].reshape(-1, 2).copy(), snapshots, np.array(head[:5]), head[5])


def _serve(connection, parent_end, build: Callable[[], Sequence[Plant]], settings_of: Callable | None) -> None:
    """The child: build the aircraft, say what they are (and their settings, ``settings_of``), then fly requests and
    write settings until told to stop (an empty request) or orphaned (``parent_end``, the parent's end of the pipe
    that the fork copied, closed here: its end closing ends ``recv``)."""
    parent_end.close()
    try:
        aircraft = list(build())
        settings = [{t.name: t for t in settings_of(a)} if settings_of is not None else {} for a in aircraft]
        connection.send_bytes(_DESCRIBED + pickle.dumps([
            (a.kind, a.state, a.snapshot(), a.altitude_m, [(t.name, t.read(), t.minimum, t.maximum) for t in s.values()])
            for a, s in zip(aircraft, settings)]))
        while True:
            request = connection.recv_bytes()
            if not request:
                return
            if request[:1] == _SET:
                index, name, value = pickle.loads(request[1:])
                settings[index][name].write(value)
                continue
            index, frames, duration_s, airspeed, roll, altitude = _REQUEST.unpack(request[1:])
            command = np.array([airspeed, roll])
            plane = aircraft[index]
            if not math.isnan(altitude):
                plane.set_altitude(altitude)
            pieces, snapshots = [], []
            for f in range(frames):
                path = plane.advance_positions(command, duration_s / frames if frames > 1 else duration_s)
                pieces.append(path if f == 0 else path[1:])
                snapshots.append(plane.snapshot())
            connection.send_bytes(_packed(np.concatenate(pieces, axis=0), snapshots, plane.state, plane.altitude_m))
    except EOFError:  # the parent is gone
        return
    except BaseException:
        try:
            connection.send_bytes(_FAILED + pickle.dumps(PlantProcessError(traceback.format_exc())))
        except (OSError, EOFError):
            pass


class PlantProcess:
    """A child process that builds the aircraft (``build``, called there) and flies them on request.

    Use as a context manager, or ``close`` it: the child stops when told, or when this process's end of the pipe
    closes (its parent died).
    """

    @staticmethod
    def worthwhile() -> bool:
        """Whether a plant process can run here (the ``fork`` start method) and has a core of its own (2 or more
        usable by this process)."""
        usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        return usable > 1 and "fork" in multiprocessing.get_all_start_methods()

    def __init__(self, build: Callable[[], Sequence[Plant]], settings_of: Callable | None = None) -> None:
        """``settings_of``: called in the child on each aircraft built, the settings a caller may read and write
        (objects with ``name``, ``read()``, ``write(value)``, ``minimum`` and ``maximum``: ``bridge.tunables``'s)."""
        context = multiprocessing.get_context("fork")  # the child inherits ``build`` and what it refers to
        self._connection, child_end = context.Pipe()
        self._process = context.Process(target=_serve, args=(child_end, self._connection, build, settings_of),
                                        name="plant-process", daemon=True)
        self._process.start()
        child_end.close()
        self._pending: list[tuple[int, int]] = []
        """(aircraft, frames) of the requests not answered yet, in the order sent."""
        self._aircraft: list[RemoteAircraft] | None = None

    @property
    def aircraft(self) -> list[RemoteAircraft]:
        """The aircraft the child built, as this process reads them. The first read waits for the child to have built
        them (the caller can do its own set-up meanwhile: the child builds in parallel)."""
        if self._aircraft is None:
            try:
                described = self._receive()
            except BaseException:
                self._stop()
                raise
            self._aircraft = [RemoteAircraft(self, i, kind, state, snapshot, altitude, settings)
                              for i, (kind, state, snapshot, altitude, settings) in enumerate(described)]
        return self._aircraft

    def _receive(self, frames: int | None = None):
        """The next answer: the aircraft's description (pickled, once), or a step's of ``frames`` frames."""
        try:
            answer = self._connection.recv_bytes()
        except EOFError:
            raise PlantProcessError(f"the plant process died (exit code {self._process.exitcode})") from None
        if answer[:1] == _FAILED:
            raise pickle.loads(answer[1:])
        return pickle.loads(answer[1:]) if frames is None else _unpacked(answer, frames)

    def begin(self, index: int, command: np.ndarray, duration_s: float, frames: int = 1,
              altitude_m: float = math.nan) -> None:
        """Fly aircraft ``index`` ``duration_s`` under ``command`` (in ``frames`` equal calls of ``advance_positions``;
        a snapshot after each; its altitude command set first unless NaN), from now on in the child; read it
        (``RemoteAircraft``) to wait for the answer."""
        if frames < 1:
            raise ValueError(f"frames must be >= 1, got {frames}")
        self.aircraft[index]._settle()  # its earlier step first: its requests stay in order
        if len(self._pending) >= _MOST_PENDING:  # the answers waiting must fit the pipe (about 49 of 60 fine steps)
            self._answer_for(self._pending[0][0])
        airspeed, roll = np.asarray(command, dtype=float).tolist()
        try:
            self._connection.send_bytes(_FLY + _REQUEST.pack(index, frames, duration_s, airspeed, roll, altitude_m))
        except OSError:  # the child is gone: its own error, if it sent one, is in the answers still due
            self._answer_all()
            raise PlantProcessError(f"the plant process died (exit code {self._process.exitcode})") from None
        self._pending.append((index, frames))
        self.aircraft[index]._awaiting = True

    def write_setting(self, index: int, name: str, value: float) -> None:
        """Write setting ``name`` of aircraft ``index`` (one of ``RemoteAircraft.settings``) in the child, before
        whatever is asked of it next."""
        try:
            self._connection.send_bytes(_SET + pickle.dumps((index, name, float(value))))
        except OSError:
            self._answer_all()
            raise PlantProcessError(f"the plant process died (exit code {self._process.exitcode})") from None

    def _answer_all(self) -> None:
        """Take in every answer still due."""
        while self._pending:
            self._answer_for(self._pending[0][0])

    def _answer_for(self, index: int) -> None:
        """Take in the answers up to the one for aircraft ``index``."""
        while True:
            answered, frames = self._pending.pop(0)
            self.aircraft[answered]._take(self._receive(frames))
            if answered == index:
                return

    def close(self) -> None:
        """Stop the child: the answers still due are read (and dropped), so that it is not blocked writing them."""
        try:
            if self._aircraft is None and self._process.is_alive():
                self.aircraft  # the description first, so that the child is not blocked sending it
            self._answer_all()
        except PlantProcessError:
            pass
        self._stop()

    def _stop(self) -> None:
        if self._process.is_alive():
            try:
                self._connection.send_bytes(b"")
            except OSError:
                pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        self._connection.close()

    def __enter__(self) -> PlantProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RemoteAircraft:
    """One aircraft of a ``PlantProcess``, as a caller reads it: what it was after its last answered step."""

    def __init__(self, process: PlantProcess, index: int, kind: str, state: np.ndarray, snapshot: AircraftSnapshot,
                 altitude_m: float, settings: Sequence[tuple] = ()) -> None:
        self.kind = kind
        self.settings = tuple(settings)
        """(name, value when built, minimum, maximum) of each setting the child's ``settings_of`` gave."""
        self._altitude_next = math.nan
        self._process = process
        self._index = index
        self._flown = _Flown(np.asarray(state, dtype=float)[None, :2], (snapshot,), state, altitude_m)
        """The answer to the last step (before the first: the aircraft as built, ``_stepped`` false)."""
        self._stepped = False
        self._awaiting = False

    def _settle(self) -> None:
        if self._awaiting:
            self._process._answer_for(self._index)

    def _take(self, flown: _Flown) -> None:
        self._awaiting = False
        self._flown, self._stepped = flown, True

    @property
    def state(self) -> np.ndarray:
        """``[north_m, east_m, psi_rad, v_m_s, roll_rad]`` after the last step begun (waited for)."""
        self._settle()
        return self._flown.state

    @property
    def altitude_m(self) -> float:
        """Altitude above mean sea level after the last step begun (waited for)."""
        self._settle()
        return self._flown.altitude_m

    def snapshot(self) -> AircraftSnapshot:
        """The aircraft after the last step begun (waited for)."""
        self._settle()
        return self._flown.snapshots[-1]

    def set_altitude(self, altitude_m: float) -> None:
        """The altitude (AMSL) the next step flown (``advance_positions``) holds."""
        self._altitude_next = float(altitude_m)

    def advance_positions(self, command: np.ndarray, duration_s: float) -> np.ndarray:
        """A plant's ``advance_positions``, flown in the child and waited for: (north, east) at every fine step."""
        self.begin(command, duration_s, 1)
        return self.flown().positions_ne

    def begin(self, command: np.ndarray, duration_s: float, frames: int) -> None:
        """Fly ``duration_s`` under ``command`` in ``frames`` frames (the altitude of ``set_altitude``), from now on in
        the child; ``flown`` waits for it."""
        self._process.begin(self._index, command, duration_s, frames, self._altitude_next)

    def flown(self) -> _Flown:
        """The answer to the last step begun (waited for)."""
        self._settle()
        if not self._stepped:
            raise RuntimeError("no step was begun")
        return self._flown
