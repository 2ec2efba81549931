"""The virtual reference point, eq. (2.2), flown exactly for a piecewise-constant turn rate.

Frame: NED, x north, y east, course psi clockwise from north (PAPER_NOTES "Frames").
``north' = v cos(psi)``, ``east' = v sin(psi)``, ``psi' = w_r(t)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.setting_error import SettingError

__all__ = ["TurnSegment", "ReferenceTrajectory", "ReferenceState"]


@dataclass(frozen=True)
class TurnSegment:
    """The reference turns at ``rate_rad_s`` for ``start_s < t <= end_s`` (w_r of eq. 4.1)."""

    start_s: float
    end_s: float
    rate_rad_s: float

    def __post_init__(self) -> None:
        for name in ("start_s", "end_s", "rate_rad_s"):
            if not math.isfinite(getattr(self, name)):
                raise SettingError("TurnSegment", name, getattr(self, name), "must be finite")
        if self.end_s <= self.start_s:
            raise SettingError("TurnSegment", "end_s", self.end_s, "must be after {0} = " + f"{self.start_s!r}",
                               ("start_s",))


@dataclass(frozen=True)
class ReferenceState:
    """Position, course, speed and turn rate of the reference point at one time."""

    north_m: float
    east_m: float
    psi_rad: float
    """Course, clockwise from north."""
    speed_m_s: float
    turn_rate_rad_s: float
    """w_r(t), positive clockwise (to the right)."""


@dataclass(frozen=True)
class ReferenceTrajectory:
    """Reference point of eq. (2.2): constant speed, turn rate given by ``turns`` (0 elsewhere)."""

    north0_m: float
    """North of the reference point at t = 0."""
    east0_m: float
    """East of the reference point at t = 0."""
    psi0_rad: float
    """Course at t = 0, clockwise from north."""
    speed_m_s: float
    turns: tuple[TurnSegment, ...] = ()
    """The turns, sorted by start time on construction; they must not overlap."""
    max_turn_rate_rad_s: float = math.inf
    """w_max of (2.3): a turn faster than this is refused."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0):
            raise SettingError("ReferenceTrajectory", "speed_m_s", self.speed_m_s, "must be > 0")
        order = sorted(range(len(self.turns)), key=lambda i: self.turns[i].start_s)  # indices as given
        for i, j in zip(order, order[1:]):
            if self.turns[j].start_s < self.turns[i].end_s:
                raise SettingError("ReferenceTrajectory", f"turns[{j}].start_s", self.turns[j].start_s,
                                   "must not be before {0} = " + f"{self.turns[i].end_s!r} (turns must not overlap)",
                                   (f"turns[{i}].end_s",))
        for i, seg in enumerate(self.turns):
            if abs(seg.rate_rad_s) > self.max_turn_rate_rad_s:
                raise SettingError("ReferenceTrajectory", f"turns[{i}].rate_rad_s", seg.rate_rad_s,
                                   "must not exceed {0} = " + f"{self.max_turn_rate_rad_s!r} rad/s (2.3)",
                                   ("max_turn_rate_rad_s",))
        object.__setattr__(self, "turns", tuple(self.turns[i] for i in order))

    def turn_rate(self, t_s: float) -> float:
        """w_r(t): the rate of the segment with ``start < t <= end``, else 0."""
        for seg in self.turns:
            if seg.start_s < t_s <= seg.end_s:
                return seg.rate_rad_s
        return 0.0

    def _breakpoints(self, t_s: float) -> list[tuple[float, float, float]]:
        """Pieces (t_from, t_to, rate) covering [0, t_s] with constant rate on each."""
        pieces = []
        cursor = 0.0
        for seg in self.turns:
            if seg.end_s <= 0.0:
                continue
            if seg.start_s >= t_s:
                break
            start = max(seg.start_s, 0.0)
            if start > cursor:
                pieces.append((cursor, start, 0.0))
            end = min(seg.end_s, t_s)
            pieces.append((start, end, seg.rate_rad_s))
            cursor = end
        if cursor < t_s:
            pieces.append((cursor, t_s, 0.0))
        return pieces

    def at(self, t_s: float) -> ReferenceState:
        """Exact state at ``t_s >= 0`` (arcs of constant rate are integrated in closed form)."""
        if t_s < 0:
            raise ValueError(f"reference time must be >= 0, got {t_s}")
        north, east, psi = self.north0_m, self.east0_m, self.psi0_rad
        v = self.speed_m_s
        for t_from, t_to, rate in self._breakpoints(t_s):
            dt = t_to - t_from
            if abs(rate) < 1e-12:
                north += v * math.cos(psi) * dt
                east += v * math.sin(psi) * dt
            else:
                psi_end = psi + rate * dt
                north += v / rate * (math.sin(psi_end) - math.sin(psi))
                east += v / rate * (math.cos(psi) - math.cos(psi_end))
                psi = psi_end
        return ReferenceState(north, east, psi, v, self.turn_rate(t_s))

    def sample(self, times_s: np.ndarray) -> np.ndarray:
        """Rows ``[north_m, east_m, psi_rad, speed_m_s, turn_rate_rad_s]`` for each time (all >= 0).

        Vectorised over the times, with ``at``'s arithmetic in ``at``'s order: the same numbers bit
        for bit (a piece a time has not reached adds exactly zero).
        """
        t = np.asarray(times_s, dtype=float)
        if t.size and t.min() < 0:
            raise ValueError(f"reference time must be >= 0, got {t.min()}")
        v = self.speed_m_s
        north = np.full(t.shape, self.north0_m)
        east = np.full(t.shape, self.east0_m)
        psi = np.full(t.shape, self.psi0_rad)
        rate_now = np.zeros(t.shape)
        horizon = float(t.max()) if t.size else 0.0
        for t_from, t_to, rate in self._breakpoints(horizon):
            dt = np.maximum(np.minimum(t_to, t) - t_from, 0.0)
            if abs(rate) < 1e-12:
                north = north + v * np.cos(psi) * dt
                east = east + v * np.sin(psi) * dt
            else:
                psi_end = psi + rate * dt
                north = north + v / rate * (np.sin(psi_end) - np.sin(psi))
                east = east + v / rate * (np.cos(psi) - np.cos(psi_end))
                psi = psi_end
        for seg in self.turns:
            rate_now = np.where((seg.start_s < t) & (t <= seg.end_s), seg.rate_rad_s, rate_now)
        return np.column_stack([north, east, psi, np.full(t.shape, v), rate_now])
