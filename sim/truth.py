"""The world's truth over a run: separations, collisions, obstacle incursions.

Fed with every aircraft's fine-step positions for each control step, so that a conflict
between two control samples is not missed.
"""

from __future__ import annotations

import numpy as np

from mission.obstacles import Obstacle, clearances

__all__ = ["TruthMonitor"]


class TruthMonitor:
    """Accumulates what happened, one control step at a time."""

    def __init__(self, vehicles: int, obstacles: tuple[Obstacle, ...], collision_distance_m: float) -> None:
        self.vehicles = vehicles
        self.obstacles = obstacles
        self.collision_distance_m = collision_distance_m
        self._first, self._second = np.triu_indices(vehicles, 1)  # every pair i < j
        self.min_separation_m = np.inf
        self.min_obstacle_clearance_m = np.inf
        self.per_vehicle_min_clearance_m = np.full(vehicles, np.inf)
        self.collisions = 0
        self.obstacle_incursions = 0

    def observe_step(self, paths_ne: np.ndarray) -> None:
        """``paths_ne``: (fine samples, vehicles, 2) positions over one control step.

        Every pair at once (the distances as ``np.linalg.norm`` gives them, the same bits): for 100 aircraft
        4,950 pairs a step, which pair by pair took the world longer than its aircraft did.
        """
        paths_ne = np.asarray(paths_ne, dtype=float)
        if len(self._first):
            rel = paths_ne[:, self._first] - paths_ne[:, self._second]
            closest = np.sqrt(np.add.reduce(rel * rel, axis=2)).min(axis=0)  # per pair
            self.min_separation_m = min(self.min_separation_m, float(closest.min()))
            self.collisions += int(np.count_nonzero(closest < self.collision_distance_m))
        if self.obstacles:
            samples, vehicles = paths_ne.shape[:2]
            nearest = clearances(paths_ne.reshape(-1, 2), self.obstacles).reshape(samples, vehicles, -1).min(axis=(0, 2))
            self.per_vehicle_min_clearance_m = np.minimum(self.per_vehicle_min_clearance_m, nearest)
            self.obstacle_incursions += int(np.count_nonzero(nearest < 0))
            self.min_obstacle_clearance_m = float(self.per_vehicle_min_clearance_m.min())
