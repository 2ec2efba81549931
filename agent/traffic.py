"""Traffic a vehicle reports (ADSB_VEHICLE), turned into predictions for neighbours that have fallen silent.

A neighbour whose agent has died sends no more predictions; after the exchange's timeout the
controller would stop avoiding its aircraft, which still flies (it loiters after
GUID_TIMEOUT). The vehicle's ADS-B receiver keeps reporting it. ``TrafficTable`` keeps the
newest report of each aircraft, and ``stand_ins`` makes, for every neighbour that is heard
of in traffic but missing from the exchange, a prediction flown on at its reported velocity
over the horizon. It is marked as avoiding an obstacle, so that it takes priority: an
aircraft without a controller cannot yield, the others must. Only a neighbour once heard on
the exchange and silent since gets a stand-in: before the first predictions arrive (the
first steps of a run) traffic changes nothing. ``needed`` says when the agent must ask for
the reports (only then: N - 1 of them a second for each agent): while a neighbour that may come
within reach is silent or about to time out (``awaited``). One provably out of reach would be
skipped by the controller anyway; asking for it too made the reports an overload's amplifier. A
free run short of CPU delivers the heartbeats of far neighbours (``agent.reach``) a little late,
so some far neighbour was always about to time out, and every agent took N - 1 reports a second:
at 100 aircraft about 2 million in 200 s. A silent neighbour's position is known less well as
time passes (its age is added to the reach), so a dead agent's aircraft, however far, is
asked for again once it may have come within reach, and from then on for good.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controller.neighbours import NeighbourPrediction
from mavlink.dialect import mavlink
from mission.geodetic import GeodeticOrigin, north_east_of

__all__ = ["TrafficReport", "TrafficTable", "TRAFFIC_INTERVAL_S", "stand_in_delay_s"]

TRAFFIC_INTERVAL_S = 1.0
"""How often the vehicle reports the other aircraft while an agent asks for them."""


def stand_in_delay_s(sample_time_s: float, priority_lag_steps: int) -> float:
    """How long a stand-in asked for now may take to count, as the controller's reach test sees it: the report comes
    within ``TRAFFIC_INTERVAL_S`` of the request; it may arrive just after a step began and wait for the next one
    (a step); the step that flies it comes a step after the one that asked; and the controller judges reach with
    the priority's lag of ``priority_lag_steps`` steps."""
    return TRAFFIC_INTERVAL_S + (2 + priority_lag_steps) * sample_time_s


@dataclass(frozen=True)
class TrafficReport:
    """One aircraft as ADS-B reported it, in the formation's frame, at the agent's time ``time_s``."""

    vehicle_id: int
    """0-based (the ICAO address is the system id, vehicle_id + 1)."""
    time_s: float
    north_m: float
    east_m: float
    velocity_north_m_s: float
    velocity_east_m_s: float


class TrafficTable:
    """The newest ADSB_VEHICLE of each other aircraft; stand-in predictions for the silent ones."""

    def __init__(self, own_id: int, vehicles: int, origin: GeodeticOrigin, max_age_s: float = 2.0) -> None:
        self.own_id = own_id
        self.vehicles = vehicles
        self.origin = origin
        self.max_age_s = max_age_s
        self._reports: dict[int, TrafficReport] = {}
        self._last_heard: dict[int, NeighbourPrediction] = {}
        """The newest prediction heard on the exchange of each neighbour ever heard."""

    def take(self, msg, time_s: float) -> bool:
        """Keep ADSB_VEHICLE ``msg`` heard at ``time_s``; False (and ignored) unless it is another aircraft of the
        formation with valid coordinates and velocity."""
        vid = int(msg.ICAO_address) - 1
        needed = mavlink.ADSB_FLAGS_VALID_COORDS | mavlink.ADSB_FLAGS_VALID_VELOCITY
        if not (0 <= vid < self.vehicles) or vid == self.own_id or (msg.flags & needed) != needed:
            return False
        north, east = north_east_of(self.origin, msg.lat * 1e-7, msg.lon * 1e-7)
        course = math.radians(msg.heading * 0.01)
        speed = msg.hor_velocity * 0.01
        if not math.isfinite(north + east + course + speed):  # a NaN or an infinity in any of them
            return False
        self._reports[vid] = TrafficReport(vid, time_s, north, east, speed * math.cos(course), speed * math.sin(course))
        return True

    def silent(self, heard: list[NeighbourPrediction]) -> set[int]:
        """The neighbours heard on the exchange before and missing from ``heard`` now (those that get stand-ins)."""
        return self._last_heard.keys() - self._remember(heard).keys()

    def _remember(self, heard: list[NeighbourPrediction]) -> dict[int, NeighbourPrediction]:
        """The newest prediction of each neighbour in ``heard``, kept as the newest heard of it unless one newer was."""
        newest: dict[int, NeighbourPrediction] = {}
        for p in heard:
            known = newest.get(p.vehicle_id)
            if known is None or p.stamp_s > known.stamp_s:
                newest[p.vehicle_id] = p
        last = self._last_heard
        for vid, p in newest.items():
            known = last.get(vid)
            if known is None or p.stamp_s > known.stamp_s:
                last[vid] = p
        return newest

    def awaited(self, heard: list[NeighbourPrediction], t_s: float, sample_time_s: float,
                timeout_s: float) -> dict[int, NeighbourPrediction]:
        """The neighbours whose stand-in the next step may want, each with the newest prediction heard of it: those
        silent (``silent``), and those heard now that will have timed out by then unless a newer prediction comes
        (their report must be there when they do)."""
        newest = self._remember(heard)
        last = self._last_heard
        out = {vid: p for vid, p in newest.items() if t_s + sample_time_s - p.stamp_s > timeout_s + 1e-9}
        out.update((vid, last[vid]) for vid in last.keys() - newest.keys())
        return out

    def needed(self, heard: list[NeighbourPrediction], t_s: float, sample_time_s: float, timeout_s: float,
               out_of_reach: Callable[[dict[int, NeighbourPrediction]], frozenset[int]] | None = None) -> bool:
        """Whether traffic reports are needed by the next step: a neighbour is ``awaited`` that ``out_of_reach``
        (given the awaited ones, it returns the ids of those provably out of reach) does not exclude."""
        awaited = self.awaited(heard, t_s, sample_time_s, timeout_s)
        return bool(awaited) and (out_of_reach is None or bool(awaited.keys() - out_of_reach(awaited)))

    def stand_ins(self, heard: list[NeighbourPrediction], t_s: float, sample_time_s: float,
                  horizon_steps: int) -> list[NeighbourPrediction]:
        """A prediction stamped ``t_s`` for each aircraft in traffic (newer than ``max_age_s``) that was heard on the
        exchange before and that ``heard`` lacks now."""
        silent = self.silent(heard)
        out = []
        for vid, r in sorted(self._reports.items()):
            age = t_s - r.time_s
            if vid not in silent or not 0 <= age <= self.max_age_s:
                continue
            steps = np.arange(horizon_steps + 1) * sample_time_s + age  # flown on from the report to each step
            positions = np.column_stack([r.north_m + r.velocity_north_m_s * steps, r.east_m + r.velocity_east_m_s * steps])
            out.append(NeighbourPrediction(vid, t_s, sample_time_s, positions, 0.0, True))
        return out
