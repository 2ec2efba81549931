"""All aircraft of a world advanced together: one array for the kinematic plant, one by one otherwise.

``advance_positions_together(aircraft, commands, duration_s)`` is what the runners call each
frame or control step. Kinematic aircraft that share their parameters, wind and clock are
integrated as one (n, 5) array by ``propagate_many`` (the same numbers as one by one, bit for
bit), in C when a ``sim.native_kinematics.NativeKinematics`` is given (the same bits again); any
other plant (JSBSim keeps its own loop), or a kinematic aircraft whose parameters were changed
in flight, advances alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sim.kinematic_plant import KinematicAircraft, propagate_many
from sim.native_kinematics import NativeKinematics
from sim.plant import Plant

__all__ = ["advance_positions_together", "integrated_together"]


def _one_array(aircraft: Sequence[Plant]) -> bool:
    """Whether the aircraft can be integrated as one array: all kinematic with the same parameters, wind and clock."""
    first = aircraft[0]
    return all(isinstance(a, KinematicAircraft) and a.params == first.params and a.wind == first.wind
               and a.time_s == first.time_s for a in aircraft)


def integrated_together(aircraft: Sequence[Plant], native: NativeKinematics | None = None) -> bool:
    """Whether ``advance_positions_together`` integrates the fleet as one array; if not, each aircraft advances alone,
    and flying them one after the other gives the same numbers as flying them frame by frame together."""
    return _one_array(aircraft) and (native is not None or len(aircraft) > 1)


def advance_positions_together(aircraft: Sequence[Plant], commands: np.ndarray, duration_s: float,
                               native: NativeKinematics | None = None) -> np.ndarray:
    """Fly every aircraft ``duration_s`` under its row of ``commands`` (n, 2); (north, east) at every fine step,
    shape (steps + 1, n, 2). ``native``: the compiled integrator, used where it applies (the same numbers)."""
    if integrated_together(aircraft, native):
        first = aircraft[0]
        states = np.array([a.state for a in aircraft])
        path = native.propagate_many(states, commands, duration_s, first.params, first.wind) if native else None
        if path is None:
            path = propagate_many(states, commands, duration_s, first.params, first.wind, first.time_s)
        for i, a in enumerate(aircraft):
            a.flown(path[-1, i], commands[i], duration_s)
        return path[:, :, :2]
    return np.stack([a.advance_positions(np.asarray(c, dtype=float), duration_s) for a, c in zip(aircraft, commands)],
                    axis=1)
