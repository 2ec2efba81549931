"""AUTO: the simulated vehicle flies its stored mission, waypoint by waypoint, as ArduPlane does in outline.

``MissionNavigator`` holds the current item (MISSION_CURRENT's ``seq``) and, each frame, says
where to fly: the bearing to the current waypoint. Within WP_RADIUS of it, or past the line
through it square to the leg (ArduPlane's "passed waypoint": a 150 m/s jet turns on a 3 km
radius and may never come within 90 m), the item is reached (MISSION_ITEM_REACHED) and the
next navigation item becomes current. Items:

- MAV_CMD_NAV_WAYPOINT: fly to it (latitude/longitude in a global frame; the altitude AMSL for
  MAV_FRAME_GLOBAL*, above home for the *_RELATIVE_ALT frames, the current target otherwise);
- MAV_CMD_NAV_LOITER_UNLIM: fly to it and circle there (the mission stays on that item);
- MAV_CMD_NAV_RETURN_TO_LAUNCH: the mission ends in RTL;
- anything else (DO_ commands, other NAV_ commands) is skipped and counted, not simulated.

After the last item the vehicle switches to RTL (circle home), the end ArduPlane flies when a
mission has no loiter or landing at its end. No L1 controller: the course is steered to the
bearing with a first-order turn, which is enough for a ground station to see a mission flown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.mission import MissionItem
from mavlink.dialect import mavlink
from mission.geodetic import GeodeticOrigin, ned_from_geodetic

__all__ = ["NavTarget", "MissionNavigator", "FLOWN_COMMANDS"]

FLOWN_COMMANDS = (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
"""The mission items AUTO flies; the others are skipped."""
_GLOBAL = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
_RELATIVE = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
             mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)


@dataclass(frozen=True)
class NavTarget:
    """Where AUTO flies now: a point in the formation's frame, the altitude to hold, and whether to circle it."""

    north_m: float
    east_m: float
    altitude_m: float | None
    """AMSL; None: keep the target altitude in force."""
    loiter: bool


class MissionNavigator:
    """The current mission item and what reaching it means (see the module's doc)."""

    def __init__(self, origin: GeodeticOrigin) -> None:
        self.origin = origin
        self.current = 1
        """MISSION_CURRENT's seq: the item being flown (0 is home)."""
        self.skipped = 0
        """Items passed over because AUTO does not fly them."""
        self._leg_start_ne: tuple[float, float] | None = None
        """Where the current leg began (the waypoint before, or where the aircraft was when it started)."""

    def start(self, items: list[MissionItem], seq: int = 1) -> None:
        """Begin (again) at item ``seq`` (MAV_CMD_MISSION_START, MISSION_SET_CURRENT, entering AUTO)."""
        self.current = max(1, seq)
        self._leg_start_ne = None
        self._skip(items)

    def _skip(self, items: list[MissionItem]) -> None:
        while self.current < len(items) and items[self.current].command not in FLOWN_COMMANDS:
            self.current += 1
            self.skipped += 1

    def target(self, items: list[MissionItem]) -> NavTarget | None:
        """The point to fly to now; None when the mission is over (or returns to launch)."""
        self._skip(items)
        if self.current >= len(items) or items[self.current].command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return None
        item = items[self.current]
        north, east, _ = ned_from_geodetic(self.origin, item.x * 1e-7, item.y * 1e-7, 0.0)
        if item.frame in _GLOBAL:
            altitude = float(item.z)
        elif item.frame in _RELATIVE:
            altitude = self.origin.altitude_m + float(item.z)
        else:
            altitude = None
        return NavTarget(float(north), float(east), altitude, item.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM)

    def reached(self, items: list[MissionItem], north_m: float, east_m: float, radius_m: float) -> int | None:
        """If the aircraft at (north, east) is within ``radius_m`` of the current waypoint, the seq reached (and the
        next item becomes current); else None. A loiter item is never left."""
        target = self.target(items)
        if target is None or target.loiter:
            return None
        if self._leg_start_ne is None:
            self._leg_start_ne = (north_m, east_m)
        leg_n, leg_e = target.north_m - self._leg_start_ne[0], target.east_m - self._leg_start_ne[1]
        leg = math.hypot(leg_n, leg_e)
        along = ((north_m - self._leg_start_ne[0]) * leg_n + (east_m - self._leg_start_ne[1]) * leg_e) / leg if leg else 0
        near = math.hypot(north_m - target.north_m, east_m - target.east_m) <= radius_m
        if not (near or along >= leg):
            return None
        seq = self.current
        self.current += 1
        self._leg_start_ne = (target.north_m, target.east_m)
        self._skip(items)
        return seq
