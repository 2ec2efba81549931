"""Attitude as MAVLink carries it: unit quaternions [w, x, y, z], aerospace ZYX Euler angles."""

from __future__ import annotations

import math

__all__ = ["quaternion_to_euler", "euler_to_quaternion"]


def quaternion_to_euler(q) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians of a unit quaternion [w, x, y, z] (aerospace ZYX order)."""
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    """[w, x, y, z] of aerospace ZYX Euler angles given in radians."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
