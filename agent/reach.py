"""Which neighbours an agent's prediction need not reach every step: those provably out of reach.

Two aircraft farther apart than ``EncounterRules.reach_m`` cannot begin a conflict within the
pair look-ahead, so neither side's controller uses the other's prediction then (it skips them,
``FormationNmpc``). The agent sends such a neighbour its prediction only every
``heartbeat_steps`` steps (it stays in the neighbour's table, and the neighbour keeps its
position), and every step again well before a conflict could begin: the distance is judged
from positions that are up to ``uncertain_s`` old, with the heartbeat, the delivery delays
and the common stamp's lag added to it.
"""

from __future__ import annotations

import math

import numpy as np

from controller.encounters import EncounterRules
from controller.neighbours import NeighbourPrediction, distances_to

__all__ = ["heartbeat_steps", "far_neighbours"]


def heartbeat_steps(timeout_s: float, max_delay_steps: int, sample_time_s: float) -> int:
    """Steps between the predictions sent to a neighbour out of reach: as many as keep it in the neighbour's table
    (a prediction delivered up to 1 + d_max steps late must not be older than the timeout), at least 1."""
    return max(1, math.floor((timeout_s - (1 + max_delay_steps) * sample_time_s) / sample_time_s + 1e-9))


def far_neighbours(newest: dict[int, NeighbourPrediction], own_ne: np.ndarray, t_s: float, rules: EncounterRules,
                   speed_m_s: float, uncertain_s: float) -> frozenset[int]:
    """The ids of ``newest`` (each neighbour's newest prediction) provably out of reach of ``own_ne`` at ``t_s``.

    ``speed_m_s`` bounds either aircraft's ground speed; ``uncertain_s`` is added to each prediction's age.
    A neighbour never heard is not in it (it gets every prediction until it is heard).
    """
    if not newest:
        return frozenset()
    own_n, own_e = (float(x) for x in own_ne[:2])
    gaps = distances_to(own_n, own_e, [p.start_ne for p in newest.values()])
    return frozenset(vid for (vid, p), gap in zip(newest.items(), gaps)
                     if gap > rules.reach_m(speed_m_s, uncertain_s + max(t_s - p.stamp_s, 0.0)))
