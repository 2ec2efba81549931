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
the reports (only then: N - 1 of them a second for each agent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.neighbours import NeighbourPrediction
from mavlink.dialect import mavlink
from mission.geodetic import GeodeticOrigin, ned_from_geodetic

__all__ = ["TrafficReport", "TrafficTable"]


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
        self._ever_heard: set[int] = set()

    def take(self, msg, time_s: float) -> bool:
        """Keep ADSB_VEHICLE ``msg`` heard at ``time_s``; False (and ignored) unless it is another aircraft of the
        formation with valid coordinates and velocity."""
        vid = int(msg.ICAO_address) - 1
        needed = mavlink.ADSB_FLAGS_VALID_COORDS | mavlink.ADSB_FLAGS_VALID_VELOCITY
        if not (0 <= vid < self.vehicles) or vid == self.own_id or (msg.flags & needed) != needed:
            return False
        north, east, _ = ned_from_geodetic(self.origin, msg.lat * 1e-7, msg.lon * 1e-7, 0.0)
        course = math.radians(msg.heading * 0.01)
        speed = msg.hor_velocity * 0.01
        if not all(math.isfinite(x) for x in (float(north), float(east), course, speed)):
            return False
        self._reports[vid] = TrafficReport(vid, time_s, float(north), float(east), speed * math.cos(course),
                                           speed * math.sin(course))
        return True

    def silent(self, heard: list[NeighbourPrediction]) -> set[int]:
        """The neighbours heard on the exchange before and missing from ``heard`` now (those that get stand-ins)."""
        present = {p.vehicle_id for p in heard}
        self._ever_heard |= present
        return self._ever_heard - present

    def needed(self, heard: list[NeighbourPrediction], t_s: float, sample_time_s: float, timeout_s: float) -> bool:
        """Whether traffic reports are needed by the next step: a neighbour is silent (``silent``), or one heard now
        will have timed out by then unless a newer prediction comes (its report must be there when it does)."""
        if self.silent(heard):
            return True
        newest: dict[int, float] = {}
        for p in heard:
            newest[p.vehicle_id] = max(p.stamp_s, newest.get(p.vehicle_id, p.stamp_s))
        return any(t_s + sample_time_s - stamp > timeout_s + 1e-9 for stamp in newest.values())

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
