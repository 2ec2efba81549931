"""What the world's truth monitor saw over a run, in one type for every transport.

In one process it is read off ``sim.truth.TruthMonitor``; over MAVLink the bridge writes it
as ``truth.json`` and the runner reads it back. Metrics are computed from this type only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["TruthSummary"]


def _finite_or_inf(x: float | None) -> float:
    """``x`` as a float; inf for None (how truth.json writes "nothing measured")."""
    return math.inf if x is None else float(x)


def _finite_or_none(x: float) -> float | None:
    """``x`` as a float; None for inf (JSON has no infinity)."""
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class TruthSummary:
    """Separations, clearances and conflicts over a whole run (inf where nothing was measured)."""

    min_separation_m: float
    """Closest pass of any two aircraft at the plant's fine steps."""
    min_obstacle_clearance_m: float
    """Closest approach of any aircraft to an obstacle's edge (negative inside)."""
    per_vehicle_min_clearance_m: tuple[float, ...]
    """The same, per aircraft."""
    collisions: int
    """(pair, control step) counts with a fine sample closer than the collision distance."""
    obstacle_incursions: int
    """(aircraft, control step) counts with a fine sample inside an obstacle."""
    missed_deadlines: tuple[int, ...] = ()
    """Per aircraft, control steps not answered in time (MAVLink lockstep; empty in one process)."""

    @classmethod
    def from_monitor(cls, monitor, missed_deadlines=()) -> "TruthSummary":
        """The summary of a ``sim.truth.TruthMonitor`` (or anything with its attributes)."""
        return cls(monitor.min_separation_m, monitor.min_obstacle_clearance_m,
                   tuple(float(x) for x in monitor.per_vehicle_min_clearance_m),
                   int(monitor.collisions), int(monitor.obstacle_incursions), tuple(int(x) for x in missed_deadlines))

    def to_json(self) -> dict:
        """The JSON form that ``from_json`` reads back (null for an infinite distance)."""
        return {"min_separation_m": _finite_or_none(self.min_separation_m),
                "min_obstacle_clearance_m": _finite_or_none(self.min_obstacle_clearance_m),
                "per_vehicle_min_clearance_m": [_finite_or_none(x) for x in self.per_vehicle_min_clearance_m],
                "collisions": self.collisions, "obstacle_incursions": self.obstacle_incursions,
                "missed_deadlines": list(self.missed_deadlines)}

    @classmethod
    def from_json(cls, data: dict) -> "TruthSummary":
        """The summary the bridge wrote as ``truth.json`` (``formation sitl --truth``); null means inf."""
        return cls(_finite_or_inf(data["min_separation_m"]), _finite_or_inf(data["min_obstacle_clearance_m"]),
                   tuple(_finite_or_inf(x) for x in data["per_vehicle_min_clearance_m"]),
                   int(data["collisions"]), int(data["obstacle_incursions"]),
                   tuple(int(x) for x in data["missed_deadlines"]))
