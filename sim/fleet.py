"""All aircraft of a world advanced together: one array for the kinematic plant, one by one otherwise.

``advance_positions_together(aircraft, commands, duration_s)`` is what the runners call each
frame or control step; ``FramesAhead`` flies one of them through a lockstep period. Kinematic aircraft that share their parameters, wind and clock are
integrated as one (n, 5) array by ``propagate_many`` (the same numbers as one by one, bit for
bit), in C when a ``sim.native_kinematics.NativeKinematics`` is given (the same bits again); any
other plant (JSBSim keeps its own loop), or a kinematic aircraft whose parameters were changed
in flight, advances alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sim.kinematic_plant import KinematicAircraft, propagate_many
from sim.native_kinematics import NativeKinematics
from sim.plant import Plant

__all__ = ["advance_positions_together", "integrated_together", "FramesAhead"]


def _one_array(aircraft: Sequence[Plant]) -> bool:
    """Whether the aircraft can be integrated as one array: all kinematic with the same parameters, wind and clock."""
    first = aircraft[0]
    return all(isinstance(a, KinematicAircraft) and a.params == first.params and a.wind == first.wind
               and a.time_s == first.time_s for a in aircraft)


def integrated_together(aircraft: Sequence[Plant], native: NativeKinematics | None = None) -> bool:
    """Whether ``advance_positions_together`` integrates the fleet as one array; if not, each aircraft advances alone,
    and flying them one after the other gives the same numbers as flying them frame by frame together."""
    return _one_array(aircraft) and (native is not None or len(aircraft) > 1)


def advance_positions_together(aircraft: Sequence[Plant], commands: np.ndarray, duration_s: float,
                               native: NativeKinematics | None = None) -> np.ndarray:
    """Fly every aircraft ``duration_s`` under its row of ``commands`` (n, 2); (north, east) at every fine step,
    shape (steps + 1, n, 2). ``native``: the compiled integrator, used where it applies (the same numbers)."""
    if integrated_together(aircraft, native):
        first = aircraft[0]
        states = np.array([a.state for a in aircraft])
        path = native.propagate_many(states, commands, duration_s, first.params, first.wind) if native else None
        if path is None:
            path = propagate_many(states, commands, duration_s, first.params, first.wind, first.time_s)
        for i, a in enumerate(aircraft):
            a.flown(path[-1, i], commands[i], duration_s)
        return path[:, :, :2]
    return np.stack([a.advance_positions(np.asarray(c, dtype=float), duration_s) for a, c in zip(aircraft, commands)],
                    axis=1)


class FramesAhead:
    """One aircraft flown frame after frame through ``frames`` frames of ``frame_s`` (a lockstep period, nothing
    coming in), each frame under the command its vehicle gives then (``advance``).

    A kinematic aircraft with the compiled integrator (``native``) is integrated to the last frame in one
    call under the first frame's command, and again from any frame whose command differs (a vehicle's command
    holds within a period unless it starts to loiter, flies a mission or keeps a ground speed): the same bits as a
    call a frame (``NativeKinematics.propagate_many``'s ``repeats``), and the clock and the bookkeeping altitude
    still move frame by frame. Calling the integrator once a frame for one aircraft cost 37 us a call, more than
    the 20 aircraft's own telemetry. Any other aircraft advances a frame at a time.
    """

    def __init__(self, aircraft: Plant, frame_s: float, frames: int, native: NativeKinematics | None = None) -> None:
        self.aircraft = aircraft
        self.frame_s = frame_s
        self._left = frames
        self._native = native if isinstance(aircraft, KinematicAircraft) else None
        self._path: np.ndarray | None = None
        """The states integrated ahead, (fine steps + 1, 5), from the frame ``_at`` starts at on."""
        self._command: tuple[float, float] | None = None
        self._at = 0
        self._steps = 0

    def advance(self, airspeed_m_s: float, roll_rad: float) -> np.ndarray:
        """Fly the next frame under (``airspeed_m_s``, ``roll_rad``); its (north, east) at every fine step, shape
        (steps + 1, 2), as ``advance_positions`` gives them."""
        if self._left <= 0:
            raise ValueError("FramesAhead: every frame of the period is flown")
        self._left -= 1
        a = self.aircraft
        command = np.array([airspeed_m_s, roll_rad])
        if self._native is None:
            return a.advance_positions(command, self.frame_s)
        if self._path is None or self._command != (airspeed_m_s, roll_rad):
            path = self._native.propagate_many(a.state[None, :], command[None, :], self.frame_s, a.params, a.wind,
                                               repeats=self._left + 1)
            if path is None:  # a wind that is not steady: frame by frame, in numpy
                self._native = None
                return a.advance_positions(command, self.frame_s)
            self._path, self._command, self._at = path[:, 0], (airspeed_m_s, roll_rad), 0
            self._steps = (len(path) - 1) // (self._left + 1)
        rows = self._path[self._at: self._at + self._steps + 1]
        self._at += self._steps
        a.flown(rows[-1], command, self.frame_s)
        return rows[:, :2]
