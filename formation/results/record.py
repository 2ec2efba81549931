"""What a run flew, step by step: the one record metrics, trajectory.csv and plots read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RunRecord", "TRAJECTORY_COLUMNS", "priority_ranks"]

TRAJECTORY_COLUMNS = (
    "time_s", "vehicle", "x_m", "y_m", "psi_rad", "v_m_s", "roll_rad", "v_cmd_m_s", "roll_cmd_rad",
    "x_des_m", "y_des_m", "distance_error_m", "priority", "solve_time_ms", "solver_ok",
)
"""The columns of trajectory.csv, in order (the names of RESULTS.md; x is north, y is east)."""


def priority_ranks(keys: list) -> np.ndarray:
    """Rank of each vehicle at one step, 1 = highest priority: vehicles sorted by their keys, lowest first."""
    order = sorted(range(len(keys)), key=lambda v: keys[v])
    ranks = np.empty(len(keys), dtype=int)
    for rank, v in enumerate(order, start=1):
        ranks[v] = rank
    return ranks


@dataclass
class RunRecord:
    """Arrays indexed [step, vehicle, ...]; x is north and y is east (NED, PAPER_NOTES).

    ``state`` is the true state at the step's time, ``command`` what the vehicle's
    controller sent at that time, ``priority`` the vehicle's rank at that step
    (1 = highest priority among all vehicles, from the broadcast keys).
    """

    sample_time_s: float
    """The control step Ts."""
    vehicle_ids: tuple[int, ...]
    """The vehicles' ids (0-based), in the order of the vehicle axis."""
    time_s: np.ndarray
    """(K,) time of each step."""
    state: np.ndarray
    """(K, V, 5) north_m, east_m, psi_rad, v_m_s, roll_rad."""
    command: np.ndarray
    """(K, V, 2) airspeed command (m/s) and roll command (rad)."""
    initial_command: np.ndarray
    """(V, 2) the command in force before the first step."""
    desired_ne: np.ndarray
    """(K, V, 2) north and east of the vehicle's formation slot (m)."""
    priority: np.ndarray
    """(K, V) int rank, 1 = highest priority."""
    solve_time_ms: np.ndarray
    """(K, V) wall time of the NMPC solve, milliseconds (NaN where unknown)."""
    solver_ok: np.ndarray
    """(K, V) bool: the solver's result was used (solved, or a feasible last iterate)."""
    obstacle_avoidance: np.ndarray
    """(K, V) bool: obstacle penalty on."""
    collision_avoidance: np.ndarray
    """(K, V) bool: collision penalty on."""
    solver_status: np.ndarray | None = None
    """(K, V) str: the solver's return status ("" where unknown); None when the source has none (a log)."""
    slots_known: bool = True
    """False for a log replayed without a scenario: no slot, so trajectory.csv leaves x_des_m, y_des_m and
    distance_error_m empty (metrics.json says null), and ``desired_ne`` holds the positions only for the plots."""

    @classmethod
    def blank(cls, sample_time_s: float, vehicles: int, steps: int, fill: float,
              initial_command: np.ndarray | None = None) -> "RunRecord":
        """A record of ``steps`` steps of ``vehicles`` vehicles (ids 0..V-1), to be filled in step by step.

        States, commands, desired slots and solve times start at ``fill``; the priorities at 0, the
        flags false. ``initial_command`` defaults to zeros.
        """
        return cls(
            sample_time_s=sample_time_s, vehicle_ids=tuple(range(vehicles)), time_s=np.arange(steps) * sample_time_s,
            state=np.full((steps, vehicles, 5), fill), command=np.full((steps, vehicles, 2), fill),
            initial_command=np.zeros((vehicles, 2)) if initial_command is None else initial_command,
            desired_ne=np.full((steps, vehicles, 2), fill), priority=np.zeros((steps, vehicles), dtype=int),
            solve_time_ms=np.full((steps, vehicles), fill), solver_ok=np.zeros((steps, vehicles), dtype=bool),
            obstacle_avoidance=np.zeros((steps, vehicles), dtype=bool),
            collision_avoidance=np.zeros((steps, vehicles), dtype=bool),
            solver_status=np.full((steps, vehicles), "", dtype=object),
        )

    @property
    def distance_error_m(self) -> np.ndarray:
        """(K, V) distance from each vehicle to its desired slot, metres."""
        return np.linalg.norm(self.state[:, :, :2] - self.desired_ne, axis=2)

    def rows(self):
        """trajectory.csv rows, one per vehicle per step, in TRAJECTORY_COLUMNS order."""
        err = self.distance_error_m
        for k, t in enumerate(self.time_s):
            for v, vid in enumerate(self.vehicle_ids):
                s = self.state[k, v]
                desired = ((self.desired_ne[k, v, 0], self.desired_ne[k, v, 1], err[k, v]) if self.slots_known
                           else ("", "", ""))
                yield (
                    float(t), vid, s[0], s[1], s[2], s[3], s[4], self.command[k, v, 0], self.command[k, v, 1],
                    *desired, int(self.priority[k, v]), self.solve_time_ms[k, v], int(bool(self.solver_ok[k, v])),
                )
