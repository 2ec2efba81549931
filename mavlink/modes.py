"""ArduPlane's flight modes: HEARTBEAT.custom_mode numbers (the dialect's PLANE_MODE) and their short names."""

from __future__ import annotations

from types import MappingProxyType

from mavlink.dialect import mavlink

__all__ = ["MANUAL", "FBWA", "GUIDED", "LOITER", "RTL", "AUTO", "ARDUPLANE_MODE_NAMES", "FIXED_WING_AUTO_MODES", "mode_name"]

MANUAL = mavlink.PLANE_MODE_MANUAL
"""The pilot's sticks drive the surfaces directly."""
FBWA = mavlink.PLANE_MODE_FLY_BY_WIRE_A
"""The pilot's sticks command roll and pitch; the autopilot holds them."""
GUIDED = mavlink.PLANE_MODE_GUIDED
"""The companion computer commands the vehicle: the mode the agents fly in."""
LOITER = mavlink.PLANE_MODE_LOITER
"""Circle about the point where the mode was entered (MAVSDK's hold)."""
RTL = mavlink.PLANE_MODE_RTL
"""Fly home and circle about it."""
AUTO = mavlink.PLANE_MODE_AUTO
"""Fly the stored mission."""

ARDUPLANE_MODE_NAMES = MappingProxyType({
    mavlink.PLANE_MODE_MANUAL: "MANUAL", mavlink.PLANE_MODE_CIRCLE: "CIRCLE", mavlink.PLANE_MODE_STABILIZE: "STABILIZE",
    mavlink.PLANE_MODE_TRAINING: "TRAINING", mavlink.PLANE_MODE_ACRO: "ACRO", FBWA: "FBWA",
    mavlink.PLANE_MODE_FLY_BY_WIRE_B: "FBWB", mavlink.PLANE_MODE_CRUISE: "CRUISE",
    mavlink.PLANE_MODE_AUTOTUNE: "AUTOTUNE", mavlink.PLANE_MODE_AUTO: "AUTO", mavlink.PLANE_MODE_RTL: "RTL",
    mavlink.PLANE_MODE_LOITER: "LOITER", mavlink.PLANE_MODE_TAKEOFF: "TAKEOFF", GUIDED: "GUIDED",
    mavlink.PLANE_MODE_INITIALIZING: "INITIALISING",
})
"""The short names ArduPlane announces (``Mode GUIDED``), by mode number."""

FIXED_WING_AUTO_MODES = MappingProxyType({m: ARDUPLANE_MODE_NAMES[m] for m in (
    GUIDED, mavlink.PLANE_MODE_AUTO, mavlink.PLANE_MODE_RTL, mavlink.PLANE_MODE_LOITER, mavlink.PLANE_MODE_CIRCLE,
    mavlink.PLANE_MODE_TAKEOFF)})
"""The modes in which the autopilot, not the pilot, flies the roll and airspeed loops."""


def mode_name(number: int) -> str:
    """ArduPlane's name of mode ``number``, or ``MODE<number>`` for one it does not have."""
    return ARDUPLANE_MODE_NAMES.get(number, f"MODE{number}")
