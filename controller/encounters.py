"""Who yields in a pair: an order that both UAVs of the pair compute alike ("agreed" priority).

The paper's rule (3.3) compares a UAV's current error with its neighbour's delayed one.
Two UAVs closing with similar errors then each see the other's older, larger error and
both keep their course; the order can also flip in the middle of an encounter. Here both
sides decide from the same numbers:

* **One time stamp.** At time t both look at stamp E = t - lag Ts (``priority_lag_steps``,
  at least the largest delivery delay in steps): the neighbour's prediction sent at E and
  their own, kept for the purpose. Both hold both messages, so both compare the same keys
  (priority_key: obstacle avoidance first, then the error in whole cm, then the id). When
  a message of stamp E is missing, the newest one before it is used (and the own prediction
  of that stamp): the two sides can then disagree, which only a lost or late message causes.
* **One order per encounter (hysteresis).** A conflict begins at E when the pair is closer
  than ``encounter_radius_m``, or its closest point of approach under constant velocity is
  closer than 2 d_D within ``collision_lookahead_s``; it lasts until the pair is farther
  than the encounter radius and no longer closing to a miss inside it. Meanwhile the order
  taken when it began is kept; only a UAV busy avoiding an obstacle (at E, on one side
  only) takes priority, and keeps it until the encounter ends (when its avoidance ended
  first, handing priority back mid-encounter left the new yielder too little time).
* **The same arithmetic.** Positions are rounded to float32 (as the wire carries them) and
  every pair quantity is computed with the lower id first, so both sides get the same bits.

The state is one order per neighbour, updated once per new stamp (processing a stamp twice
changes nothing), so both sides, fed the same stamps, hold the same state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from controller.neighbours import NeighbourPrediction

__all__ = ["EncounterRules", "closest_approach", "closest_approach_ne", "in_conflict", "PairOrders", "at_stamp"]


@dataclass(frozen=True)
class EncounterRules:
    """When a pair is in conflict, for the order's hysteresis."""

    encounter_radius_m: float
    """Closer than this at the common stamp: in conflict."""
    conflict_miss_m: float
    """A closest approach closer than this (2 d_D) ..."""
    lookahead_s: float
    """... within this many seconds under constant velocity: in conflict."""

    def reach_m(self, speed_m_s: float, uncertain_s: float = 0.0) -> float:
        """How far apart two aircraft no faster than ``speed_m_s`` (over ground) must be, their positions known to
        ``uncertain_s`` (the age of what is known of them), for no conflict to begin: the closest approach within
        the look-ahead is then beyond both the encounter radius and the conflict miss."""
        return max(self.encounter_radius_m, self.conflict_miss_m) + 2.0 * speed_m_s * (self.lookahead_s + uncertain_s)


def closest_approach(rel_ne, rel_vel_ne, horizon_s: float) -> tuple[float, float]:
    """(time, miss distance) of the closest approach of two points in constant relative motion.

    ``rel_ne`` and ``rel_vel_ne`` are the other's position and velocity relative to one's own
    (2 numbers each); the time is clipped to [0, ``horizon_s``]. See ``closest_approach_ne``.
    """
    return closest_approach_ne(float(rel_ne[0]), float(rel_ne[1]), float(rel_vel_ne[0]), float(rel_vel_ne[1]),
                               horizon_s)


def closest_approach_ne(rel_n: float, rel_e: float, rel_vn: float, rel_ve: float,
                        horizon_s: float) -> tuple[float, float]:
    """``closest_approach`` of the relative position (``rel_n``, ``rel_e``) and velocity (``rel_vn``, ``rel_ve``).

    Every product and sum is rounded on its own, in this order, so that every machine gets the
    same bits (both sides of a pair must: their priority depends on it). numpy's ``a @ b``
    would not do: it calls the BLAS kernel picked for the CPU, which on this project's
    machines fuses the multiply-add (a different last bit for a quarter of random pairs) and on
    a CPU without FMA does not.
    """
    w2 = rel_vn * rel_vn + rel_ve * rel_ve
    t = 0.0 if w2 <= 1e-12 else min(max(-(rel_n * rel_vn + rel_e * rel_ve) / w2, 0.0), horizon_s)
    return t, math.hypot(rel_n + t * rel_vn, rel_e + t * rel_ve)


def in_conflict(a: NeighbourPrediction, b: NeighbourPrediction, rules: EncounterRules, *, ongoing: bool = False) -> bool:
    """Whether the pair is in conflict at the stamp of ``a`` and ``b`` (symmetric in a and b, bit for bit).

    A conflict begins when the pair is closer than the encounter radius, or its closest approach
    within the look-ahead is closer than ``conflict_miss_m``. An ``ongoing`` one lasts while the
    pair is closer than the encounter radius or still closing to a miss inside it: the yielder's
    own turn, which opens the miss past ``conflict_miss_m``, does not end it before they pass.
    """
    if a.vehicle_id > b.vehicle_id:
        a, b = b, a
    an, ae, avn, ave = a.wire_start  # positions and velocities rounded as the wire rounds
    bn, be, bvn, bve = b.wire_start
    rel_n, rel_e = bn - an, be - ae
    if math.hypot(rel_n, rel_e) < rules.encounter_radius_m:
        return True
    t_cpa, miss = closest_approach_ne(rel_n, rel_e, bvn - avn, bve - ave, rules.lookahead_s)
    if ongoing:
        return t_cpa > 0 and miss < rules.encounter_radius_m
    return miss < rules.conflict_miss_m


def at_stamp(history: Sequence[NeighbourPrediction], stamp_s: float) -> NeighbourPrediction | None:
    """The newest prediction of ``history`` (sorted by stamp) stamped at or before ``stamp_s``, or None."""
    for p in reversed(history):  # sorted: the last at or before is the first from the end
        if p.stamp_s <= stamp_s + 1e-9:
            return p
    return None


class PairOrders:
    """One vehicle's view of who yields to whom, neighbour by neighbour (see the module's doc)."""

    def __init__(self, own_id: int, rules: EncounterRules) -> None:
        self.own_id = own_id
        self.rules = rules
        self._locked: dict[int, bool] = {}  # neighbour id -> own vehicle yields, while in conflict
        self._seen_stamp: dict[int, float] = {}

    def yields_to(self, mine: NeighbourPrediction, theirs: NeighbourPrediction) -> bool:
        """Whether the own vehicle yields to ``theirs``, both predictions of the same (common) stamp."""
        j = theirs.vehicle_id
        if j == self.own_id or mine.vehicle_id != self.own_id:
            raise ValueError(f"need the own prediction (id {self.own_id}) and a neighbour's, got ids {mine.vehicle_id}, {j}")
        own_key, their_key = mine.priority, theirs.priority
        one_avoids_obstacle = own_key.not_avoiding_obstacle != their_key.not_avoiding_obstacle
        if self._seen_stamp.get(j) != theirs.stamp_s:
            self._seen_stamp[j] = theirs.stamp_s
            if not in_conflict(mine, theirs, self.rules, ongoing=j in self._locked):
                self._locked.pop(j, None)
            elif one_avoids_obstacle:  # the obstacle avoider takes priority, and keeps it to the encounter's end
                self._locked[j] = own_key.not_avoiding_obstacle
            else:
                self._locked.setdefault(j, their_key < own_key)
        if one_avoids_obstacle:
            return own_key.not_avoiding_obstacle  # the one avoiding an obstacle keeps its course
        locked = self._locked.get(j)
        return their_key < own_key if locked is None else locked

    def yields_at(self, stamp_s: float, own_by_stamp: Mapping[float, NeighbourPrediction],
                  their_history: Sequence[NeighbourPrediction]) -> bool | None:
        """Whether the own vehicle yields, decided at the common ``stamp_s`` (t - lag Ts) from both sides' predictions.

        ``own_by_stamp`` holds the own predictions by stamp, ``their_history`` the neighbour's sorted
        by stamp. The neighbour's prediction is the newest at or before ``stamp_s``, the own one of
        that same stamp. None (undecided) when either is missing: in the first lag steps of a
        flight, or when one side started later.
        """
        theirs = at_stamp(their_history, stamp_s)
        if theirs is None:
            return None
        mine = own_by_stamp.get(theirs.stamp_s)
        return None if mine is None else self.yields_to(mine, theirs)

    def forget(self, vehicle_id: int) -> None:
        """Drop what is held about one neighbour (one out of reach: no conflict can be ongoing with it)."""
        self._locked.pop(vehicle_id, None)
        self._seen_stamp.pop(vehicle_id, None)

    def forget_all_but(self, heard_ids) -> None:
        """Drop what is held about the neighbours no longer heard."""
        for j in [j for j in self._seen_stamp if j not in heard_ids]:
            self._locked.pop(j, None)
            del self._seen_stamp[j]
