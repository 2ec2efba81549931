"""Formation geometry, eq. (2.4): a slot fixed in the reference point's body frame.

Offsets are (lateral-right, forward) in metres (PAPER_NOTES); they rotate with the course,
so the arrow always points along the track. Works on floats, numpy arrays and casadi
symbols alike (only ``cos``/``sin`` of the course are needed, passed in by the caller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mission.setting_error import SettingError

__all__ = ["SlotOffset", "slot_position"]


@dataclass(frozen=True)
class SlotOffset:
    """A UAV's place in the formation, in the reference point's frame."""

    right_m: float
    """Metres to the right of the reference point, across its course (negative: to the left)."""
    forward_m: float
    """Metres ahead of the reference point, along its course (negative: behind)."""

    def __post_init__(self) -> None:
        for name in ("right_m", "forward_m"):
            if not math.isfinite(getattr(self, name)):
                raise SettingError("SlotOffset", name, getattr(self, name), "must be finite")


def slot_position(ref_north_m, ref_east_m, cos_psi, sin_psi, offset: SlotOffset):
    """Desired (north, east) of a slot: p_r + forward * (cos, sin) + right * (-sin, cos)."""
    north = ref_north_m + offset.forward_m * cos_psi - offset.right_m * sin_psi
    east = ref_east_m + offset.forward_m * sin_psi + offset.right_m * cos_psi
    return north, east

