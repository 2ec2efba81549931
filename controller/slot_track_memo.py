"""The slot's track over the horizon, sampled for many steps at once and looked up by time.

``VehicleMission.slot_track`` is vectorised over its times, so sampling the N + 1 times of one
step costs as much as sampling a hundred: about 40 numpy calls on a handful of numbers, 60 us,
a sixth of an NMPC step. A step at t needs the times t + k Ts; the next step, at t + Ts, needs
all but the first of them again. So the memo samples the times of ``block_steps`` steps ahead
at once and keeps each time's row. Every row is the one ``slot_track`` gives for that time
alone (it is computed element by element: a time does not change another's row), so a step's
track is bit for bit what sampling its own times gives; a time not in the memo (another
caller's clock, a step skipped) samples a new block.
"""

from __future__ import annotations

import numpy as np

from controller.vehicle_mission import VehicleMission

__all__ = ["SlotTrackMemo"]


class SlotTrackMemo:
    """``mission.slot_track`` at t + k Ts, k = 0..N, from rows sampled ``block_steps`` steps ahead."""

    def __init__(self, mission: VehicleMission, sample_time_s: float, horizon_steps: int,
                 block_steps: int = 64) -> None:
        if block_steps < 1:
            raise ValueError(f"block_steps must be >= 1, got {block_steps}")
        self._mission = mission
        self._steps = sample_time_s * np.arange(horizon_steps + 1)
        self._block = sample_time_s * np.arange(horizon_steps + 1 + block_steps)
        self._rows = np.empty((0, 6))
        self._index: dict[float, int] = {}
        """Each time of the block sampled last -> its row of ``_rows``."""

    def track(self, t_s: float) -> np.ndarray:
        """Rows [north, east, cos psi_d, sin psi_d, v_d, roll_d] of the slot at t_s + k Ts, k = 0..N (a new array)."""
        times = (t_s + self._steps).tolist()
        index = self._index
        if not all(t in index for t in times):
            block = t_s + self._block
            self._rows = self._mission.slot_track(block)
            index = self._index = {t: i for i, t in enumerate(block.tolist())}
        at = [index[t] for t in times]
        if at[-1] - at[0] == len(at) - 1:  # consecutive rows (a time is never twice in a block): one slice
            return self._rows[at[0]: at[-1] + 1].copy()
        return self._rows[at]
