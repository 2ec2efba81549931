"""Physical constants and angle conventions that every part of the system shares."""

from __future__ import annotations

import math

__all__ = ["GRAVITY_M_S2", "wrap_pi", "nearest_angle"]

GRAVITY_M_S2 = 9.80665
"""Standard gravity (m/s^2): the coordinated-turn rate is g tan(roll) / v."""


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` in [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def nearest_angle(angle_rad: float, reference_rad: float) -> float:
    """``angle_rad`` plus a whole number of turns, within half a turn of ``reference_rad`` (continuous heading)."""
    return reference_rad + (angle_rad - reference_rad + math.pi) % (2.0 * math.pi) - math.pi  # this order: bit-exact runs
