"""A slot's track as the air sees it: the ground-frame track of ``VehicleMission.slot_track`` in a wind.

The slots move in the ground frame; the model's psi and v are air-relative (docs/weather.md).
The air velocity the slot asks for is its ground velocity minus the wind, and the
roll is the coordinated turn of that air velocity: a ground velocity g turning at w turns the
air velocity a = g - wind at w (a . g) / |a|^2.
"""

from __future__ import annotations

import numpy as np

from mission.physics import GRAVITY_M_S2

__all__ = ["air_relative_track"]


def air_relative_track(track: np.ndarray, wind_ne) -> np.ndarray:
    """Rows [north, east, cos psi_a, sin psi_a, v_a, roll_a] of ``track`` (slot_track's rows) in the wind ``wind_ne``.

    The track is returned as it is when the wind is exactly zero.
    """
    w_n, w_e = float(wind_ne[0]), float(wind_ne[1])
    if w_n == 0 and w_e == 0:
        return track
    v = track[:, 4]
    g_n, g_e = v * track[:, 2], v * track[:, 3]
    a_n, a_e = g_n - w_n, g_e - w_e
    v_a = np.maximum(np.hypot(a_n, a_e), 1.0)  # a wind as fast as the slot's ground velocity: no course; 1 m/s floor
    turn = GRAVITY_M_S2 * np.tan(track[:, 5]) / v  # the ground velocity's turn rate
    air_turn = turn * (a_n * g_n + a_e * g_e) / v_a**2
    out = track.copy()
    out[:, 2], out[:, 3], out[:, 4] = a_n / v_a, a_e / v_a, v_a
    out[:, 5] = np.arctan(v_a * air_turn / GRAVITY_M_S2)
    return out
