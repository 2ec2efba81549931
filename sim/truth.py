"""The world's truth over a run: separations, collisions, obstacle incursions.

Fed with every aircraft's fine-step positions for each control step, so that a conflict
between two control samples is not missed.
"""

from __future__ import annotations

import numpy as np

from mission.obstacles import Obstacle, clearances

__all__ = ["pair_indices", "TruthMonitor"]


def pair_indices(vehicles: int) -> list[tuple[int, int]]:
    """Every pair (i, j) of vehicles with i < j."""
    return [(i, j) for i in range(vehicles) for j in range(i + 1, vehicles)]


class TruthMonitor:
    """Accumulates what happened, one control step at a time."""

    def __init__(self, vehicles: int, obstacles: tuple[Obstacle, ...], collision_distance_m: float) -> None:
        self.vehicles = vehicles
        self.obstacles = obstacles
        self.collision_distance_m = collision_distance_m
        self.pairs = pair_indices(vehicles)
        self.min_separation_m = np.inf
        self.min_obstacle_clearance_m = np.inf
        self.per_vehicle_min_clearance_m = np.full(vehicles, np.inf)
        self.collisions = 0
        self.obstacle_incursions = 0

    def observe_step(self, paths_ne: np.ndarray) -> None:
        """``paths_ne``: (fine samples, vehicles, 2) positions over one control step."""
        for i, j in self.pairs:
            d = np.linalg.norm(paths_ne[:, i] - paths_ne[:, j], axis=1)
            self.min_separation_m = min(self.min_separation_m, float(d.min()))
            if d.min() < self.collision_distance_m:
                self.collisions += 1
        if self.obstacles:
            for v in range(self.vehicles):
                c = clearances(paths_ne[:, v], self.obstacles).min()
                self.per_vehicle_min_clearance_m[v] = min(self.per_vehicle_min_clearance_m[v], float(c))
                if c < 0:
                    self.obstacle_incursions += 1
            self.min_obstacle_clearance_m = float(self.per_vehicle_min_clearance_m.min())
