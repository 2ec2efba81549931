"""Geometry behind the obstacle and collision penalties, eqs. (3.3)-(3.7).

All functions take casadi expressions or floats (they use only ``casadi`` operators).
l^sp (3.4) is read as PAPER_NOTES asks: the closest approach of the current straight
course to the obstacle's *boundary*, for obstacles ahead only, computed with dot and
cross products of the heading unit vector instead of cot(psi).
"""

from __future__ import annotations

import casadi as ca

__all__ = ["clearance", "course_closest_approach", "ahead_weight", "within_reach"]

_EPS_M2 = 1.0  # keeps sqrt smooth at zero (1 m^2: far below any distance that matters)


def clearance(north, east, obs_north, obs_east, radius):
    """l^s: distance from the UAV to the obstacle's circle (negative inside)."""
    return ca.sqrt((north - obs_north) ** 2 + (east - obs_east) ** 2 + _EPS_M2) - radius


def course_closest_approach(north, east, cos_psi, sin_psi, obs_north, obs_east, radius, sqrt=ca.sqrt):
    """(along, l^sp): distance ahead to the closest point of the course, and the clearance there.

    Pass ``sqrt=math.sqrt`` to evaluate it on floats without building casadi values.
    """
    rel_n = obs_north - north
    rel_e = obs_east - east
    along = rel_n * cos_psi + rel_e * sin_psi
    cross = rel_n * sin_psi - rel_e * cos_psi
    return along, sqrt(cross**2 + _EPS_M2) - radius


def ahead_weight(along, softness_m: float = 100.0):
    """Smooth 0..1 switch, ~1 for an obstacle ahead, ~0 for one behind."""
    return 0.5 * (1 + ca.tanh(along / softness_m))


def within_reach(along, reach_m, softness_m: float = 100.0):
    """Smooth 0..1 switch, ~1 while the closest approach is less than ``reach_m`` ahead."""
    return 0.5 * (1 - ca.tanh((along - reach_m) / softness_m))
