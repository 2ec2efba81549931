"""What a run flew, step by step: the one record metrics, trajectory.csv and plots read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RunRecord", "TRAJECTORY_COLUMNS"]

TRAJECTORY_COLUMNS = (
    "time_s", "vehicle", "x_m", "y_m", "psi_rad", "v_m_s", "roll_rad", "v_cmd_m_s", "roll_cmd_rad",
    "x_des_m", "y_des_m", "distance_error_m", "priority", "solve_time_ms", "solver_ok",
)


@dataclass
class RunRecord:
    """Arrays indexed [step, vehicle, ...]; x is north and y is east (NED, PAPER_NOTES).

    ``state`` is the true state at the step's time, ``command`` what the vehicle's
    controller sent at that time, ``priority`` the vehicle's rank at that step
    (1 = highest priority among all vehicles, from the broadcast keys).
    """

    sample_time_s: float
    vehicle_ids: tuple[int, ...]
    time_s: np.ndarray            # (K,)
    state: np.ndarray             # (K, V, 5) north, east, psi, v, roll
    command: np.ndarray           # (K, V, 2) v_cmd, roll_cmd
    initial_command: np.ndarray   # (V, 2) the command in force before the first step
    desired_ne: np.ndarray        # (K, V, 2)
    priority: np.ndarray          # (K, V) int rank
    solve_time_ms: np.ndarray     # (K, V)
    solver_ok: np.ndarray         # (K, V) bool
    obstacle_avoidance: np.ndarray   # (K, V) bool: obstacle penalty on
    collision_avoidance: np.ndarray  # (K, V) bool: collision penalty on

    @property
    def distance_error_m(self) -> np.ndarray:
        return np.linalg.norm(self.state[:, :, :2] - self.desired_ne, axis=2)

    def rows(self):
        """trajectory.csv rows, one per vehicle per step, in TRAJECTORY_COLUMNS order."""
        err = self.distance_error_m
        for k, t in enumerate(self.time_s):
            for v, vid in enumerate(self.vehicle_ids):
                s = self.state[k, v]
                yield (
                    float(t), vid, s[0], s[1], s[2], s[3], s[4], self.command[k, v, 0], self.command[k, v, 1],
                    self.desired_ne[k, v, 0], self.desired_ne[k, v, 1], err[k, v], int(self.priority[k, v]),
                    self.solve_time_ms[k, v], int(bool(self.solver_ok[k, v])),
                )
