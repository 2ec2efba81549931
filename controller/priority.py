"""The priority rule of Section 3.3, computed the same way on every vehicle.

Higher priority: a UAV busy avoiding an obstacle; then the smaller tracking error; ties
broken by the smaller vehicle id. Errors are compared after rounding to a resolution so
that tiny numeric differences between vehicles' copies cannot flip the order.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["PriorityKey", "priority_key", "has_priority_over"]

ERROR_RESOLUTION_M = 0.01


class PriorityKey(NamedTuple):
    """Sorts from highest priority (smallest key) to lowest."""

    not_avoiding_obstacle: bool
    error_cm: int
    vehicle_id: int


def priority_key(vehicle_id: int, distance_error_m: float, avoiding_obstacle: bool) -> PriorityKey:
    """The key that orders ``vehicle_id`` among its neighbours (smaller: higher priority)."""
    return PriorityKey(not avoiding_obstacle, round(distance_error_m / ERROR_RESOLUTION_M), vehicle_id)


def has_priority_over(mine: PriorityKey, theirs: PriorityKey) -> bool:
    """True when the owner of ``mine`` keeps its course and the other one avoids."""
    if mine.vehicle_id == theirs.vehicle_id:
        raise ValueError(f"a vehicle is not its own neighbour (id {mine.vehicle_id})")
    return mine < theirs
