"""Static circular obstacles (Section 3.2) and the clearance to their boundary."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.setting_error import SettingError

__all__ = ["Obstacle", "clearances"]


@dataclass(frozen=True)
class Obstacle:
    """A circle no aircraft may enter: centre (north_m, east_m) in the formation's NED frame, radius in metres."""

    north_m: float
    east_m: float
    radius_m: float

    def __post_init__(self) -> None:
        for name in ("north_m", "east_m"):
            if not math.isfinite(getattr(self, name)):
                raise SettingError("Obstacle", name, getattr(self, name), "must be finite")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise SettingError("Obstacle", "radius_m", self.radius_m, "must be > 0")

    def clearance(self, north_m: float, east_m: float) -> float:
        """l^s of eq. (3.4): distance to the circle, negative inside."""
        return math.hypot(north_m - self.north_m, east_m - self.east_m) - self.radius_m


def clearances(points_ne: np.ndarray, obstacles: tuple[Obstacle, ...]) -> np.ndarray:
    """Clearance of each point (rows north, east) to each obstacle: shape (points, obstacles)."""
    points = np.atleast_2d(points_ne)
    if not obstacles:
        return np.empty((len(points), 0))
    centres = np.array([[o.north_m, o.east_m] for o in obstacles])
    radii = np.array([o.radius_m for o in obstacles])
    return np.linalg.norm(points[:, None, :] - centres[None, :, :], axis=2) - radii[None, :]
