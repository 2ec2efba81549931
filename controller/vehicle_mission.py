"""What one aircraft knows of the mission, and the track of its slot that the NMPC follows."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mission.geometry import SlotOffset, slot_position
from mission.obstacles import Obstacle
from mission.physics import GRAVITY_M_S2
from mission.reference import ReferenceTrajectory

__all__ = ["VehicleMission"]


@dataclass(frozen=True)
class VehicleMission:
    """What one aircraft knows of the mission: its id, its slot, the reference, the obstacles."""

    vehicle_id: int
    """This aircraft's id (also the priority rule's tie-breaker, Section 3.3)."""
    slot: SlotOffset
    """Its place in the formation, in the reference point's frame (eq. 2.4)."""
    reference: ReferenceTrajectory
    """The virtual reference point the formation follows (eq. 2.2)."""
    obstacles: tuple[Obstacle, ...] = ()
    """The circular no-fly zones of the mission."""

    def __post_init__(self) -> None:
        if not isinstance(self.vehicle_id, int) or self.vehicle_id < 0:
            raise ValueError(f"vehicle_id must be an integer >= 0, got {self.vehicle_id!r}")

    def slot_track(self, times_s: np.ndarray) -> np.ndarray:
        """Rows [north, east, cos psi_d, sin psi_d, v_d, roll_d] of the slot at ``times_s``.

        The slot is a point of the rigid frame that moves with the reference; in a turn of
        rate w its velocity is (v_r - w r) forward + (w f) right (offset f forward, r right),
        and its coordinated-turn roll is atan(v_slot w / g).
        """
        rows = self.reference.sample(times_s)
        psi, v_r, w = rows[:, 2], rows[:, 3], rows[:, 4]
        c, s = np.cos(psi), np.sin(psi)
        f, r = self.slot.forward_m, self.slot.right_m
        north, east = slot_position(rows[:, 0], rows[:, 1], c, s, self.slot)
        v_fwd = v_r - w * r
        v_right = w * f
        speed = np.hypot(v_fwd, v_right)
        course = psi + np.arctan2(v_right, v_fwd)
        roll = np.arctan(speed * w / GRAVITY_M_S2)
        return np.column_stack([north, east, np.cos(course), np.sin(course), speed, roll])
