"""The roll laws the simulated autopilot flies when no controller commands the roll: toward a course, about a circle.

Pure functions of the aircraft's snapshot. LOITER, RTL and the guided timeout circle
(``circle_roll``); AUTO steers to the bearing of its waypoint (``course_roll``).
"""

from __future__ import annotations

import math

from mission.physics import GRAVITY_M_S2, wrap_pi
from sim.snapshot import AircraftSnapshot

__all__ = ["course_over_ground", "course_roll", "circle_roll"]


def course_over_ground(snapshot: AircraftSnapshot) -> float:
    """The direction of the ground velocity, rad; the heading below 1 m/s, where the course means nothing."""
    moving = math.hypot(snapshot.velocity_north_m_s, snapshot.velocity_east_m_s) > 1.0
    return math.atan2(snapshot.velocity_east_m_s, snapshot.velocity_north_m_s) if moving else snapshot.yaw_rad


def course_roll(snapshot: AircraftSnapshot, wanted_course_rad: float, gain_1_s: float) -> float:
    """Roll of a coordinated turn toward ``wanted_course_rad`` at ``gain_1_s`` per radian of course error."""
    v = max(snapshot.airspeed_m_s, 1.0)
    return math.atan(gain_1_s * wrap_pi(wanted_course_rad - course_over_ground(snapshot)) * v / GRAVITY_M_S2)


def circle_roll(snapshot: AircraftSnapshot, centre_ne: tuple[float, float], radius_m: float, gain_1_s: float) -> float:
    """Roll that circles clockwise about ``centre_ne`` at ``radius_m``: the circle's own bank, plus a turn toward it.

    The course aimed at is the circle's tangent turned toward the centre by atan((d - R) / (R / 2)):
    outside the circle it points in, inside it points out, on it it follows it.
    """
    v = max(snapshot.airspeed_m_s, 1.0)
    north, east = snapshot.north_m - centre_ne[0], snapshot.east_m - centre_ne[1]
    distance = math.hypot(north, east)
    bearing = math.atan2(east, north)  # from the centre to the aircraft
    wanted = bearing + math.pi / 2 + math.atan2(distance - radius_m, radius_m / 2)
    rate = v / radius_m + gain_1_s * wrap_pi(wanted - course_over_ground(snapshot))
    return math.atan(rate * v / GRAVITY_M_S2)
