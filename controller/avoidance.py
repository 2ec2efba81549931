"""Which neighbours one UAV avoids at a step, and what the NLP's collision terms get of each.

For every neighbour heard (its predictions, oldest first): out of reach, it is skipped
(``EncounterRules.reach_m``: no conflict can begin); else the priority decides whether this UAV
yields (``safe`` mode: the order both sides compute alike, ``controller.encounters``; the other
modes: the paper's rule), the last resort may make it avoid anyway, and the switches say which
penalties are on. The nearest ``max_neighbours`` of those avoided fill the NLP's neighbour block
(``controller.problem``). The state kept between steps: the pair orders, the own predictions
the common stamp looks up, and each neighbour's last closest-approach miss.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from controller.encounters import EncounterRules, PairOrders, closest_approach_ne
from controller.neighbours import AT_ONCE_FROM, NeighbourPrediction, aligned_many, distances_to
from controller.priority import PriorityKey, has_priority_over
from controller.problem import NEIGHBOUR_EXTRA
from controller.settings import NmpcSettings

__all__ = ["NeighbourAvoidance"]


class NeighbourAvoidance:
    """One UAV's choice of the neighbours it avoids, step by step (see the module's doc)."""

    def __init__(self, settings: NmpcSettings, own_id: int) -> None:
        self.settings = settings
        self.own_id = own_id
        safe = settings.safety
        self._orders = PairOrders(own_id, EncounterRules(
            safe.encounter_radius_m, 2 * safe.protected_radius_m, safe.collision_lookahead_s))
        self._own_by_stamp: dict[float, NeighbourPrediction] = {}
        self._last_miss: dict[int, float] = {}  # neighbour id -> the current CPA's miss at the step before
        self._lag_s = settings.priority_lag_steps * settings.sample_time_s
        """Safe mode's common stamp lies this far back (``controller.encounters``)."""

    @property
    def rules(self) -> EncounterRules:
        """When a pair is in conflict (safe mode's hysteresis); its ``reach_m`` bounds who can come close."""
        return self._orders.rules

    def remember(self, own: NeighbourPrediction) -> None:
        """Keep the own predictions the neighbours may still compare against (the timeout plus the lag)."""
        keep_s = self.settings.neighbour_timeout_s + self.settings.priority_lag_steps * self.settings.sample_time_s
        self._own_by_stamp = {s: p for s, p in self._own_by_stamp.items() if own.stamp_s - s <= keep_s + 1e-9}
        self._own_by_stamp.setdefault(own.stamp_s, own)  # the first of a stamp

    def block(self, t_s: float, state: np.ndarray, guess_states: np.ndarray, own_key: PriorityKey,
              neighbours: Sequence[NeighbourPrediction], wind: np.ndarray) -> tuple[list[int], np.ndarray]:
        """(ids yielded to, the NLP's neighbour block): aligned positions, velocities and switches of the nearest
        neighbours this UAV must avoid at ``t_s`` (``guess_states``: the warm start's; ``wind``: flown in)."""
        n = self.settings.horizon_steps
        block = np.zeros((2 * n + NEIGHBOUR_EXTRA, self.settings.max_neighbours))
        heard = _by_vehicle(neighbours, self.own_id, self.settings.sample_time_s, t_s)
        self._orders.forget_all_but(heard)
        safe_mode = self.settings.penalty == "safe"
        last_miss, self._last_miss = self._last_miss, {}
        wind_n, wind_e = wind.tolist()
        reach_speed = self.settings.limits.speed_max_m_s + math.hypot(wind_n, wind_e)
        lag_s = self._lag_s
        own_n, own_e, psi, speed = state[:4].tolist()
        own_vel = (speed * math.cos(psi) + wind_n, speed * math.sin(psi) + wind_e)
        guess_ne = guess_states[0], guess_states[1]
        ts = self.settings.sample_time_s
        avoided = []  # (vid, positions, cpa, velocity over the first step, position now) of those this UAV may avoid
        for vid, history, positions, (now_n, now_e, next_n, next_e) in self._in_reach(heard, t_s, own_n, own_e,
                                                                                     reach_speed, lag_s):
            cpa = self._current_cpa(now_n - own_n, now_e - own_e, own_vel, next_n - now_n, next_e - now_e) \
                if safe_mode else None
            if cpa is not None:
                self._last_miss[vid] = cpa[1]
            if self._yields_to(t_s, own_key, history) or self._emergency(cpa, last_miss.get(vid)):
                avoided.append((vid, positions, cpa, ((next_n - now_n) / ts, (next_e - now_e) / ts), (now_n, now_e)))
        candidates = []
        for (vid, positions, cpa, velocity, _), d_now, switches in zip(avoided, *self._pair_switches(own_n, own_e,
                                                                                                      guess_ne, avoided)):
            if any(switches):
                candidates.append((d_now, vid, positions, switches, velocity))
        candidates.sort(key=lambda c: (c[0], c[1]))
        yielding = []
        for slot, (_, vid, positions, (near, ahead), velocity) in enumerate(candidates[: self.settings.max_neighbours]):
            block[: 2 * n, slot] = positions[1:].ravel()
            block[2 * n:, slot] = (float(near), float(ahead), *velocity)
            yielding.append(vid)
        return yielding, block

    def _in_reach(self, heard: dict[int, list[NeighbourPrediction]], t_s: float, own_n: float, own_e: float,
                  reach_speed: float, lag_s: float) -> list[tuple]:
        """(id, history, aligned positions, [north, east now, north, east next]) of each neighbour of ``heard`` within
        reach (``EncounterRules.reach_m``); those beyond it are forgotten. The alignments go one by one for few
        neighbours and all at once for many (``aligned_many``: the same numbers)."""
        n = self.settings.horizon_steps
        reach_m = self._orders.rules.reach_m
        newest = [history[-1] for history in heard.values()]
        gaps = distances_to(own_n, own_e, [p.start_ne for p in newest])
        in_reach = []
        for (vid, history), p, gap in zip(heard.items(), newest, gaps):
            if gap > reach_m(reach_speed, lag_s + t_s - p.stamp_s):
                self._orders.forget(vid)  # no conflict can begin or go on with it: nothing to compute
            else:
                in_reach.append((vid, history))
        aligned = aligned_many([history[-1] for _, history in in_reach], t_s, n)
        return [(vid, history, positions, now_next) for (vid, history), positions, now_next
                in zip(in_reach, aligned, aligned[:, :2].reshape(-1, 4).tolist())]

    def _current_cpa(self, rel_n: float, rel_e: float, own_vel: tuple[float, float], step_n: float,
                     step_e: float) -> tuple[float, float]:
        """(time, miss) of the closest approach now, both flying on: the neighbour (``rel_n``, ``rel_e``) from this
        UAV, which flies at its ground velocity ``own_vel``; the neighbour as predicted, (``step_n``, ``step_e``)
        in its first step."""
        ts = self.settings.sample_time_s
        return closest_approach_ne(rel_n, rel_e, step_n / ts - own_vel[0], step_e / ts - own_vel[1],
                                   self.settings.safety.collision_lookahead_s)

    def _emergency(self, cpa: tuple[float, float] | None, miss_before_m: float | None) -> bool:
        """Safe mode's last resort: the CPA (None outside safe mode), less than ``emergency_lookahead_s``
        away, will be closer than 0.75 d_D: its miss now, or, once the miss is inside the protected zone
        (d_D), the miss carried to the CPA's time at the rate it shrank since the step before
        (``miss_before_m``; None when the neighbour was not heard).

        Then the UAV with priority avoids too, whatever the order says: the yielder alone can
        no longer make it (it is squeezed between several neighbours, or the order changed late).
        The trend catches a yielder that is losing: squeezed between two UAVs crossing its path,
        its miss fell 20-45 m a step and was still 166 m 4 s before the closest approach (paper_arrow
        seed 100, 95.5 m apart in the end without it). A yielder holding its miss near d_D
        (head-on: it loses a metre or two a step) is left to pass alone, and so is one whose miss is
        still outside the protected zone. (Counting the trend there too made UAVs in their slots leave
        them for a UAV passing through the formation: JSBSim paper_arrow seed 1 in a 10 m/s crosswind
        reached its formation at 163.5 s instead of 118.5 s.)
        """
        safe = self.settings.safety
        if cpa is None or safe.emergency_lookahead_s <= 0:
            return False
        t_cpa, miss = cpa
        if t_cpa >= safe.emergency_lookahead_s:
            return False
        if miss < 0.75 * safe.protected_radius_m:
            return True
        if miss_before_m is None or miss >= safe.protected_radius_m:
            return False
        rate = min(miss - miss_before_m, 0.0) / self.settings.sample_time_s
        return miss + rate * t_cpa < 0.75 * safe.protected_radius_m

    def _yields_to(self, t_s: float, own_key: PriorityKey, history: list[NeighbourPrediction]) -> bool:
        """Whether this UAV yields to the neighbour of ``history`` (its predictions, oldest first)."""
        if self.settings.penalty != "safe":  # the paper's rule: own error now against the neighbour's newest
            return not has_priority_over(own_key, history[-1].priority)
        decided = self._orders.yields_at(t_s - self._lag_s, self._own_by_stamp, history)
        return True if decided is None else decided  # undecided (the first lag steps): both sides yield

    def _pair_switches(self, own_n: float, own_e: float, guess_ne: tuple[np.ndarray, np.ndarray],
                       avoided: list[tuple]) -> tuple[list[float], list[tuple[bool, bool]]]:
        """(distance now, (near, look-ahead)) of each neighbour of ``avoided`` (its aligned positions second, its CPA
        third: None outside safe mode; its position now last): whether the protected-zone penalty and the pair
        look-ahead are on at time k (``guess_ne``: the warm start's north and east rows)."""
        if not avoided:
            return [], []
        two_d_d = 2 * self.settings.safety.protected_radius_m
        d_now = distances_to(own_n, own_e, [a[-1] for a in avoided])
        if self.settings.penalty == "paper":
            return d_now, [(d < two_d_d, False) for d in d_now]
        if len(avoided) < AT_ONCE_FROM:  # one by one, the plan's distances only when the neighbour is not near now
            near = [d < two_d_d or float(np.hypot(guess_ne[0] - p[:, 0], guess_ne[1] - p[:, 1]).min()) < two_d_d
                    for d, (_, p, _, _, _) in zip(d_now, avoided)]
        else:  # (neighbours, N + 1) distances at once: the same bits
            positions = np.stack([a[1] for a in avoided])
            guess_min = np.hypot(guess_ne[0] - positions[:, :, 0], guess_ne[1] - positions[:, :, 1]).min(axis=1).tolist()
            near = [d < two_d_d or g < two_d_d for d, g in zip(d_now, guess_min)]
        return d_now, [(n, cpa is not None and cpa[1] < two_d_d) for n, (_, _, cpa, _, _) in zip(near, avoided)]


def _by_vehicle(predictions: Sequence[NeighbourPrediction], own_id: int, sample_time_s: float,
                t_s: float) -> dict[int, list[NeighbourPrediction]]:
    """The predictions of each other vehicle, oldest first (one stamp once).

    Predictions of another sample time or stamped after ``t_s`` are left out: no neighbour
    flying this scenario sends them (the exchange refuses them first; this is the controller's
    own guard, since aligning one with a tiny sample time would take (t - stamp) / Ts steps).
    In the order ``NeighbourTable.fresh`` gives them (by id, then by stamp, each stamp once) they are taken as
    they come (343 predictions, 49 neighbours: 44 us); in any other, grouped and sorted.
    """
    latest = t_s + 1e-9
    tolerance = 1e-9 * sample_time_s
    ordered: dict[int, list[NeighbourPrediction]] = {}
    current: list[NeighbourPrediction] = []
    last_id, last_stamp = None, 0.0
    for p in predictions:
        vid, stamp = p.vehicle_id, p.stamp_s
        if vid == own_id or not (stamp <= latest and abs(p.sample_time_s - sample_time_s) <= tolerance):
            continue
        if vid == last_id and stamp > last_stamp:
            current.append(p)
        elif last_id is None or vid > last_id:
            current = ordered[vid] = [p]
        else:
            return _grouped(predictions, own_id, sample_time_s, latest, tolerance)
        last_id, last_stamp = vid, stamp
    return ordered


def _grouped(predictions: Sequence[NeighbourPrediction], own_id: int, sample_time_s: float, latest: float,
             tolerance: float) -> dict[int, list[NeighbourPrediction]]:
    """``_by_vehicle`` of predictions in any order (of a stamp given twice, the last)."""
    grouped: dict[int, dict[float, NeighbourPrediction]] = {}
    for p in predictions:
        if p.vehicle_id == own_id or not (p.stamp_s <= latest and abs(p.sample_time_s - sample_time_s) <= tolerance):
            continue
        grouped.setdefault(p.vehicle_id, {})[p.stamp_s] = p
    return {vid: [by_stamp[s] for s in sorted(by_stamp)] for vid, by_stamp in sorted(grouped.items())}
