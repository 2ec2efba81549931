"""Neighbours' delayed predictions, Section 3.3: align by time stamp, extend by eq. (3.8).

UAV j computes at time t_j a prediction of its positions at t_j, t_j + Ts, ..., t_j + N Ts.
It reaches UAV i late. At time t, i needs j's positions at t, t + Ts, ..., t + N Ts: it
reads the part the message still covers and fills the rest by the linear recurrence
``p(n) = 2 p(n-1) - p(n-2)`` (3.8), i.e. constant velocity from the last two points.
"""

from __future__ import annotations

import bisect
import contextlib
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from controller.priority import PriorityKey, priority_key

__all__ = ["NeighbourPrediction", "aligned_positions", "aligned_many", "distances_to", "NeighbourTable"]

AT_ONCE_FROM = 8
"""Predictions of several ages left to align; fewer are aligned (``aligned_many``) one by one."""


@dataclass(frozen=True)
class NeighbourPrediction:
    """What one UAV tells its neighbours after each solve (all a network could carry)."""

    vehicle_id: int
    stamp_s: float
    sample_time_s: float
    positions_ne: np.ndarray = field(repr=False)
    distance_error_m: float
    avoiding_obstacle: bool
    start_ne: tuple[float, float] = field(init=False, repr=False, compare=False)
    """The position at the stamp, (north, east)."""
    priority: PriorityKey = field(init=False, repr=False, compare=False)
    """The sender's priority key (``controller.priority``), from its id, error and obstacle flag."""
    _wire_start: tuple | None = field(default=None, init=False, repr=False, compare=False)
    _aligned: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    """(age, N) -> ``aligned_positions``' read-only array: every receiver of one message (in one process) and every
    pair check reads the same numbers, computed once."""

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions_ne, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] < 2:
            raise ValueError(f"positions_ne must have shape (n >= 2, 2), got {pos.shape}")
        flat = pos.ravel().tolist()
        _check_values(self.vehicle_id, self.stamp_s, self.sample_time_s, flat, self.distance_error_m)
        pos.setflags(write=False)
        object.__setattr__(self, "positions_ne", pos)
        object.__setattr__(self, "start_ne", (flat[0], flat[1]))
        object.__setattr__(self, "priority", priority_key(self.vehicle_id, self.distance_error_m, self.avoiding_obstacle))

    @classmethod
    def from_flat(cls, vehicle_id: int, stamp_s: float, sample_time_s: float, flat_ne: list[float],
                  distance_error_m: float, avoiding_obstacle: bool) -> NeighbourPrediction:
        """The prediction whose points are ``flat_ne`` = [north 0, east 0, north 1, ...]: what the constructor gives
        for them reshaped to (n, 2), after the same checks, at a third of its cost."""
        if len(flat_ne) < 4 or len(flat_ne) % 2:
            raise ValueError(f"positions_ne must have shape (n >= 2, 2), got {len(flat_ne)} numbers")
        _check_values(vehicle_id, stamp_s, sample_time_s, flat_ne, distance_error_m)
        pos = np.array(flat_ne, dtype=float).reshape(-1, 2)
        pos.setflags(write=False)
        return cls._built(vehicle_id, stamp_s, sample_time_s, pos, distance_error_m, avoiding_obstacle)

    @classmethod
    def many(cls, vehicle_ids: list[int], stamps_s: list[float], sample_times_s: list[float], positions_ne: np.ndarray,
             distance_errors_m: list[float], avoiding_obstacle: list[bool]) -> list[NeighbourPrediction | None]:
        """One prediction per row (``positions_ne`` of shape (rows, n, 2), its rows' positions; the lists one item a
        row), None for a row the constructor refuses: its checks on every row at once (the neighbour link reads a
        step's predictions so, 49 at 50 aircraft). The rows' positions stay views of one read-only array."""
        pos = np.array(positions_ne, dtype=float)
        if pos.ndim != 3 or pos.shape[2] != 2 or pos.shape[1] < 2:
            raise ValueError(f"positions_ne must have shape (rows, n >= 2, 2), got {pos.shape}")
        stamps, errors = np.asarray(stamps_s, dtype=float), np.asarray(distance_errors_m, dtype=float)
        sample_times = np.asarray(sample_times_s, dtype=float)
        ok = np.isfinite(pos).all(axis=(1, 2)) & (sample_times > 0) & np.isfinite(stamps) \
            & np.isfinite(errors) & (errors >= 0)
        pos.setflags(write=False)
        starts = pos[:, 0].tolist()
        with np.errstate(all="ignore") if not ok.all() else contextlib.nullcontext():  # refused rows: anything
            wire = pos[:, :2].astype(np.float32).astype(float).reshape(-1, 4)  # n0, e0, n1, e1 as the wire has them
            wire[:, 2] = (wire[:, 2] - wire[:, 0]) / sample_times
            wire[:, 3] = (wire[:, 3] - wire[:, 1]) / sample_times
        built = cls._built
        return [built(vid, stamp, ts, row, error, avoiding, tuple(start), tuple(wire_start)) if good else None
                for vid, stamp, ts, row, error, avoiding, start, wire_start, good
                in zip(vehicle_ids, stamps_s, sample_times_s, pos, distance_errors_m, avoiding_obstacle, starts,
                       wire.tolist(), ok.tolist())]  # each wire start as ``wire_start`` computes it, all rows at once

    @classmethod
    def _built(cls, vehicle_id: int, stamp_s: float, sample_time_s: float, pos: np.ndarray, distance_error_m: float,
               avoiding_obstacle: bool, start_ne: tuple[float, float] | None = None,
               wire_start: tuple[float, float, float, float] | None = None) -> NeighbourPrediction:
        """The prediction of values already checked (``pos``: read-only, shape (n >= 2, 2); ``start_ne``: its first
        row, if known; ``wire_start``: as the property computes it, if known), every field set as the constructor sets
        it (``tests/controller/test_neighbours.py`` compares them field by field)."""
        out = object.__new__(cls)
        object.__setattr__(out, "__dict__", {
            "vehicle_id": vehicle_id, "stamp_s": stamp_s, "sample_time_s": sample_time_s, "positions_ne": pos,
            "distance_error_m": distance_error_m, "avoiding_obstacle": avoiding_obstacle,
            "start_ne": tuple(pos[0].tolist()) if start_ne is None else start_ne,
            "priority": priority_key(vehicle_id, distance_error_m, avoiding_obstacle), "_wire_start": wire_start,
            "_aligned": {}})
        return out

    @property
    def wire_start(self) -> tuple[float, float, float, float]:
        """(north, east, v north, v east): the position at the stamp and the velocity over the first predicted step,
        from the positions rounded to float32 as the wire carries them (what the agreed priority compares,
        ``controller.encounters``); computed on first use (functools' cached_property takes a lock each time)."""
        if self._wire_start is None:
            n0, e0, n1, e1 = self.positions_ne[:2].astype(np.float32).ravel().tolist()
            object.__setattr__(self, "_wire_start", (n0, e0, (n1 - n0) / self.sample_time_s, (e1 - e0) / self.sample_time_s))
        return self._wire_start

    def age_steps(self, t_s: float) -> int:
        """d_k: how many samples old this prediction is at time ``t_s``."""
        return int(round((t_s - self.stamp_s) / self.sample_time_s))


def _check_values(vehicle_id: int, stamp_s: float, sample_time_s: float, flat_ne: list[float],
                  distance_error_m: float) -> None:
    """Raise ValueError unless the positions are finite, the sample time positive, the stamp finite and the error
    finite and >= 0 (what ``NeighbourPrediction`` checks besides the shape)."""
    if not all(map(math.isfinite, flat_ne)):
        raise ValueError(f"positions_ne of vehicle {vehicle_id} holds non-finite values")
    if not (sample_time_s > 0 and math.isfinite(stamp_s)):
        raise ValueError(f"bad stamp_s={stamp_s} or sample_time_s={sample_time_s}")
    if not (math.isfinite(distance_error_m) and distance_error_m >= 0):
        raise ValueError(f"distance_error_m must be finite and >= 0, got {distance_error_m}")


def aligned_positions(prediction: NeighbourPrediction, t_s: float, horizon_steps: int) -> np.ndarray:
    """j's positions at t_s + s Ts for s = 0..N, shape (N + 1, 2), extended by (3.8); read-only (kept for the
    next caller of the same age)."""
    age = prediction.age_steps(t_s)
    if age < 0:
        raise ValueError(f"prediction of vehicle {prediction.vehicle_id} is stamped in the future ({age} steps)")
    kept = prediction._aligned.get((age, horizon_steps))
    if kept is not None:
        return kept
    known = prediction.positions_ne
    needed_last = age + horizon_steps
    if needed_last < len(known):
        out = known[age : needed_last + 1]  # a view of the read-only positions
    else:
        rows = []
        (n2, e2), (n1, e1) = known[-2:].tolist()
        for n in range(len(known), needed_last + 1):
            n2, e2, n1, e1 = n1, e1, 2.0 * n1 - n2, 2.0 * e1 - e2
            if n >= age:
                rows.append((n1, e1))
        out = np.empty((horizon_steps + 1, 2))
        kept_rows = horizon_steps + 1 - len(rows)  # the points the message still covers
        out[:kept_rows] = known[age:]
        out[kept_rows:] = rows
    out.setflags(write=False)
    prediction._aligned[(age, horizon_steps)] = out
    return out


def distances_to(north_m: float, east_m: float, points_ne: Sequence[tuple[float, float]]) -> list[float]:
    """The distance of each point from (``north_m``, ``east_m``): ``math.hypot`` of its offset, point by point
    (within an ulp of ``np.hypot``; a fifth of its cost on floats: 0.9 against 4.2-4.8 us for four points, 5.4
    against 13 us for 49 at once)."""
    hypot = math.hypot
    return [hypot(north_m - n, east_m - e) for n, e in points_ne]


def aligned_many(predictions: Sequence[NeighbourPrediction], t_s: float, horizon_steps: int) -> np.ndarray:
    """``aligned_positions`` of each of ``predictions`` at ``t_s``, shape (predictions, N + 1, 2): the same numbers,
    extended by (3.8) for all at once (one agent aligns every neighbour in reach each step; 47 at 50 aircraft).

    Predictions of one age, none aligned yet (a step's fresh messages, delayed alike), are aligned together
    whatever their number (four: 11 against 19.5 us one by one); of several ages, each age's together from
    ``AT_ONCE_FROM`` left to align on (49 of three ages: 133-144 against 167 us by fancy indexing), one by one
    below that. Predictions of different point counts are aligned one by one. Each prediction keeps its
    alignment, as ``aligned_positions`` does: in one process, the receivers of a message align it once (at 20
    aircraft, a fifth of the neighbour work). Read-only.
    """
    if not predictions:
        return np.empty((0, horizon_steps + 1, 2))
    if len({len(p.positions_ne) for p in predictions}) > 1:
        return _read_only(np.array([aligned_positions(p, t_s, horizon_steps) for p in predictions]))
    age_list = [p.age_steps(t_s) for p in predictions]
    if min(age_list) < 0:
        late = predictions[age_list.index(min(age_list))]
        raise ValueError(f"prediction of vehicle {late.vehicle_id} is stamped in the future ({min(age_list)} steps)")
    kept = [p._aligned.get((age, horizon_steps)) for p, age in zip(predictions, age_list)]
    missing = [i for i, k in enumerate(kept) if k is None]  # in one process, the others were aligned by another receiver
    if len(missing) == len(predictions) and min(age_list) == max(age_list):
        return _aligned_alike(predictions, age_list[0], horizon_steps)
    if len(missing) < AT_ONCE_FROM:
        for i in missing:
            kept[i] = aligned_positions(predictions[i], t_s, horizon_steps)
    else:  # each age's together
        by_age: dict[int, list[int]] = {}
        for i in missing:
            by_age.setdefault(age_list[i], []).append(i)
        for age, rows in by_age.items():
            for i, aligned in zip(rows, _aligned_alike([predictions[i] for i in rows], age, horizon_steps)):
                kept[i] = aligned
    return _read_only(np.array(kept))


def _aligned_alike(predictions: Sequence[NeighbourPrediction], age: int, horizon_steps: int) -> np.ndarray:
    """``aligned_positions`` of ``predictions`` (as many points each, all ``age`` steps old) at once, read-only, each
    one's row kept as its alignment (a read-only view): (3.8) on every row at once, each element
    2 p(n-1) - p(n-2) from the last two points, as one by one."""
    known = np.array([p.positions_ne for p in predictions])  # (predictions, points, 2)
    size = known.shape[1]
    last = age + horizon_steps
    if last < size:
        out = known[:, age:last + 1]
    else:
        out = np.empty((len(predictions), horizon_steps + 1, 2))
        covered = max(size - age, 0)  # the points the messages still cover
        out[:, :covered] = known[:, age:]
        before, newest = known[:, -2], known[:, -1]
        for n in range(size, last + 1):
            before, newest = newest, 2.0 * newest - before
            if n >= age:
                out[:, n - age] = newest
    out.setflags(write=False)
    for p, row in zip(predictions, out):
        p._aligned[(age, horizon_steps)] = row
    return out


def _read_only(array: np.ndarray) -> np.ndarray:
    """``array``, made read-only."""
    array.setflags(write=False)
    return array


class NeighbourTable:
    """The predictions heard from each neighbour within the timeout, oldest first; stale ones are dropped.

    The newest one of each neighbour drives the collision penalty; the older ones let the
    "safe" priority rule look both sides' predictions up at one common stamp.

    Each neighbour's stamps are kept beside its predictions, and the ids in order: an agent of
    a 50-aircraft formation takes in 49 predictions a step, most out of stamp order (their
    seeded delays differ), and asks for the fresh ones of 49 neighbours.
    """

    def __init__(self, own_id: int, timeout_s: float) -> None:
        if not timeout_s > 0:
            raise ValueError(f"neighbour timeout_s must be > 0, got {timeout_s}")
        self.own_id = own_id
        self.timeout_s = timeout_s
        self._held: dict[int, list[NeighbourPrediction]] = {}
        self._stamps: dict[int, list[float]] = {}
        """``_held``'s stamps, list for list."""
        self._ids: list[int] = []
        """``_held``'s keys in order."""

    def receive(self, prediction: NeighbourPrediction) -> bool:
        """Keep ``prediction`` (in stamp order) unless it is the own one or a stamp already held; returns whether it was kept."""
        vid = prediction.vehicle_id
        if vid == self.own_id:
            return False
        stamp = prediction.stamp_s
        stamps = self._stamps.get(vid)
        if stamps is None:
            self._held[vid], self._stamps[vid] = [prediction], [stamp]
            bisect.insort(self._ids, vid)
            return True
        if stamp > stamps[-1]:  # the usual case in order: newer than all held (a neighbour's list is never empty)
            stamps.append(stamp)
            self._held[vid].append(prediction)
            return True
        at = bisect.bisect_left(stamps, stamp)
        if at < len(stamps) and stamps[at] == stamp:
            return False
        stamps.insert(at, stamp)
        self._held[vid].insert(at, prediction)
        return True

    def newest(self) -> dict[int, NeighbourPrediction]:
        """The newest prediction held of each neighbour, by id."""
        return {vid: held[-1] for vid, held in self._held.items() if held}

    def fresh(self, t_s: float) -> list[NeighbourPrediction]:
        """Predictions not older than the timeout at ``t_s`` and not in its future, by (vehicle id, stamp).

        Older ones are forgotten.
        """
        out = []
        timeout = self.timeout_s
        gone = []
        for vid in self._ids:
            stamps = self._stamps[vid]  # in order: the ones within the timeout are a tail, those not after t_s a head
            first = 0
            while first < len(stamps) and t_s - stamps[first] > timeout:
                first += 1
            if first == len(stamps):
                gone.append(vid)
                continue
            held = self._held[vid]
            if first:
                del stamps[:first]
                del held[:first]
            end = len(stamps)
            while end > 0 and stamps[end - 1] > t_s:
                end -= 1
            out.extend(held if end == len(held) else held[:end])
        for vid in gone:
            del self._held[vid], self._stamps[vid]
            self._ids.remove(vid)
        return out
