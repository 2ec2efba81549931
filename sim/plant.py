"""What every plant offers the world and the runners: the ``Plant`` protocol, and the checks plants share.

Two plants implement it: ``sim.kinematic_plant.KinematicAircraft`` (eq. (2.1) with first-order
inner loops) and ``sim.jsbsim_plant.JsbsimAircraft`` (a JSBSim model behind the project's inner
loop). The state is ``[north_m, east_m, psi_rad, v_m_s, roll_rad]`` in the formation's NED frame,
the command ``[airspeed_m_s, roll_rad]``.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from sim.snapshot import AircraftSnapshot

__all__ = ["Plant", "checked_initial_state", "checked_altitude"]


@runtime_checkable
class Plant(Protocol):
    """One simulated aircraft: holds its state, flies a command for a while, shows itself as telemetry."""

    kind: str
    """Which plant this is: ``"kinematic"`` or ``"jsbsim"``."""
    state: np.ndarray
    """``[north_m, east_m, psi_rad, v_m_s, roll_rad]`` now (psi continuous, never wrapped)."""

    @property
    def altitude_m(self) -> float:
        """Altitude above mean sea level now."""
        ...

    def advance(self, command: np.ndarray, duration_s: float) -> np.ndarray:
        """Fly ``duration_s`` holding ``command``; returns the state at every fine step, shape (steps + 1, 5), first = now."""
        ...

    def advance_positions(self, command: np.ndarray, duration_s: float) -> np.ndarray:
        """Like ``advance``, but returns only (north, east) at every fine step: shape (steps + 1, 2)."""
        ...

    def set_altitude(self, altitude_m: float) -> None:
        """The altitude (AMSL) to fly to from now on."""
        ...

    def snapshot(self) -> AircraftSnapshot:
        """Everything telemetry shows of the aircraft now."""
        ...

    def step_model(self, duration_s: float) -> int:
        """Step the plant's own model ``duration_s`` under the command it holds, reading out only the final state.

        The cost of the model alone, for benchmarks. Returns the number of model steps taken.
        """
        ...


def checked_initial_state(initial_state: np.ndarray) -> np.ndarray:
    """``initial_state`` as 5 floats; ``ValueError`` unless they are finite with a positive speed."""
    initial_state = np.asarray(initial_state, dtype=float)
    if initial_state.shape != (5,) or not np.all(np.isfinite(initial_state)) or initial_state[3] <= 0:
        raise ValueError(f"initial state must be 5 finite numbers with v > 0, got {initial_state}")
    return initial_state


def checked_altitude(altitude_m: float) -> float:
    """``altitude_m`` as a float; ``ValueError`` unless it is finite."""
    if not math.isfinite(altitude_m):
        raise ValueError(f"altitude must be finite, got {altitude_m!r}")
    return float(altitude_m)
