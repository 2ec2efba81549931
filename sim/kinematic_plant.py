"""The paper's aircraft as a plant: eq. (2.1) with first-order inner loops, RK4 at a fine step.

Written independently of the NMPC's casadi model on purpose (a test makes them agree).
State ``[north_m, east_m, psi_rad, v_m_s, roll_rad]`` (NED), command ``[v_cmd_m_s, roll_cmd_rad]``.
In wind the plant flies the wind triangle: psi and v are the air-relative course and the
airspeed, and the position moves with the air velocity plus the wind (steady and gusts,
``mission.wind.Wind``; turbulence is JSBSim's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.physics import GRAVITY_M_S2
from mission.setting_error import SettingError
from mission.wind import Wind
from sim.plant import checked_altitude, checked_initial_state
from sim.snapshot import AircraftSnapshot

__all__ = ["KinematicPlantParams", "kinematics", "propagate", "propagate_many", "KinematicAircraft", "CLIMB_RATE_M_S"]

CLIMB_RATE_M_S = 5.0
"""How fast the (bookkeeping) altitude moves toward its target."""


@dataclass(frozen=True)
class KinematicPlantParams:
    """The kinematic plant's inner-loop time constants and integration step."""

    alpha_v_s: float = 3.2
    """Airspeed loop time constant (the paper's alpha_v)."""
    alpha_roll_s: float = 0.6
    """Roll loop time constant (the paper's alpha_gamma)."""
    step_s: float = 0.01
    """Fixed RK4 integration step (100 Hz)."""

    def __post_init__(self) -> None:
        for name in ("alpha_v_s", "alpha_roll_s", "step_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise SettingError("KinematicPlantParams", name, value, "must be > 0")


def kinematics(t_s: float, state: np.ndarray, command: np.ndarray, params: KinematicPlantParams,
               wind_ne: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """d(state)/dt of eq. (2.1) (roll loop with alpha_roll, PAPER_NOTES) in the air mass moving at ``wind_ne``."""
    del t_s
    _, _, psi, v, roll = state
    return np.array(
        [
            v * math.cos(psi) + wind_ne[0],
            v * math.sin(psi) + wind_ne[1],
            GRAVITY_M_S2 * math.tan(roll) / v,
            (command[0] - v) / params.alpha_v_s,
            (command[1] - roll) / params.alpha_roll_s,
        ]
    )


def propagate(
    state: np.ndarray, command: np.ndarray, duration_s: float, params: KinematicPlantParams,
    wind: Wind | None = None, t0_s: float = 0.0,
) -> np.ndarray:
    """States at every fine step over ``duration_s`` with the command held: shape (steps + 1, 5).

    ``wind`` (still air if None) is evaluated at ``t0_s`` plus the time into the interval.
    """
    steps = max(1, int(round(duration_s / params.step_s)))
    h = duration_s / steps
    out = np.empty((steps + 1, 5))
    x = np.asarray(state, dtype=float).copy()
    out[0] = x
    u = np.asarray(command, dtype=float)
    still = (0.0, 0.0)
    steady = wind is None or (wind.gust_m_s == 0 and wind.turbulence == "none")
    w0 = w_half = w1 = still if wind is None else tuple(wind.steady_ne)
    for i in range(steps):
        t = i * h
        if not steady:
            w0, w_half, w1 = (tuple(wind.horizontal_ne(t0_s + t + d)) for d in (0.0, h / 2, h))
        k1 = kinematics(t, x, u, params, w0)
        k2 = kinematics(t + h / 2, x + h / 2 * k1, u, params, w_half)
        k3 = kinematics(t + h / 2, x + h / 2 * k2, u, params, w_half)
        k4 = kinematics(t + h, x + h * k3, u, params, w1)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = x
    return out


def _kinematics_many(x: np.ndarray, u: np.ndarray, params: KinematicPlantParams, wind_ne) -> np.ndarray:
    """``kinematics`` for the rows of ``x`` (n, 5) under the rows of ``u`` (n, 2), with the same operations.

    cos and sin are numpy's (bit-equal to ``math``'s here); tan is ``math.tan`` per row, since
    numpy's vectorised tan differs from it in the last bit for about 0.5 % of arguments.
    """
    psi, v, roll = x[:, 2], x[:, 3], x[:, 4]
    out = np.empty_like(x)
    out[:, 0] = v * np.cos(psi) + wind_ne[0]
    out[:, 1] = v * np.sin(psi) + wind_ne[1]
    out[:, 2] = GRAVITY_M_S2 * np.array([math.tan(r) for r in roll.tolist()]) / v
    out[:, 3] = (u[:, 0] - v) / params.alpha_v_s
    out[:, 4] = (u[:, 1] - roll) / params.alpha_roll_s
    return out


def propagate_many(states: np.ndarray, commands: np.ndarray, duration_s: float, params: KinematicPlantParams,
                   wind: Wind | None = None, t0_s: float = 0.0) -> np.ndarray:
    """``propagate`` for n aircraft at once (the same parameters and wind): shape (steps + 1, n, 5).

    Row by row the same numbers as ``propagate``, bit for bit (``tests/sim/test_dynamics.py``).
    """
    steps = max(1, int(round(duration_s / params.step_s)))
    h = duration_s / steps
    x = np.array(states, dtype=float)
    out = np.empty((steps + 1, *x.shape))
    out[0] = x
    u = np.asarray(commands, dtype=float)
    steady = wind is None or (wind.gust_m_s == 0 and wind.turbulence == "none")
    w0 = w_half = w1 = (0.0, 0.0) if wind is None else tuple(wind.steady_ne)
    for i in range(steps):
        t = i * h
        if not steady:
            w0, w_half, w1 = (tuple(wind.horizontal_ne(t0_s + t + d)) for d in (0.0, h / 2, h))
        k1 = _kinematics_many(x, u, params, w0)
        k2 = _kinematics_many(x + h / 2 * k1, u, params, w_half)
        k3 = _kinematics_many(x + h / 2 * k2, u, params, w_half)
        k4 = _kinematics_many(x + h * k3, u, params, w1)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = x
    return out


class KinematicAircraft:
    """One aircraft flying the kinematic plant: holds its state, advances under a command (a ``sim.plant.Plant``)."""

    kind = "kinematic"

    def __init__(self, initial_state: np.ndarray, params: KinematicPlantParams, altitude_m: float = 0.0,
                 wind: Wind | None = None) -> None:
        initial_state = checked_initial_state(initial_state)
        self.params = params
        self.wind = wind if wind is not None else Wind()
        if self.wind.turbulence != "none":
            raise ValueError("the kinematic plant has no turbulence model: fly turbulence on a JSBSim plant")
        self.time_s = 0.0
        """Time flown since the start (the gusts' clock)."""
        self.state = initial_state.copy()
        self.altitude_m = float(altitude_m)
        """Eq. (2.1) is planar; altitude is bookkeeping: it moves toward ``set_altitude``'s target at
        ``CLIMB_RATE_M_S`` and has no effect on the motion."""
        self._altitude_target_m = self.altitude_m
        self._climb_rate_m_s = 0.0
        self._last_command = np.array([initial_state[3], initial_state[4]])

    def advance(self, command: np.ndarray, duration_s: float) -> np.ndarray:
        """Fly ``duration_s`` holding ``command``; returns the fine-step states (first = now)."""
        path = propagate(self.state, command, duration_s, self.params, self.wind, self.time_s)
        self.flown(path[-1], command, duration_s)
        return path

    def flown(self, final_state: np.ndarray, command: np.ndarray, duration_s: float) -> None:
        """Take the state reached after ``duration_s`` under ``command`` (by ``advance``, or by ``propagate_many``
        for a fleet) and move the clock and the bookkeeping altitude on."""
        self.time_s += duration_s
        self.state = np.array(final_state, dtype=float)
        self._last_command = np.asarray(command, dtype=float).copy()
        climb = CLIMB_RATE_M_S * duration_s
        change = max(-climb, min(climb, self._altitude_target_m - self.altitude_m))
        self.altitude_m += change
        self._climb_rate_m_s = change / duration_s

    def set_wind(self, wind: Wind) -> None:
        """Fly in ``wind`` from now on (the endpoint's SIM_WIND_SPD / SIM_WIND_DIR in flight); no turbulence here."""
        if wind.turbulence != "none":
            raise ValueError("the kinematic plant has no turbulence model: fly turbulence on a JSBSim plant")
        self.wind = wind

    def set_altitude(self, altitude_m: float) -> None:
        """The altitude to move to (bookkeeping only: eq. (2.1) is planar)."""
        self._altitude_target_m = checked_altitude(altitude_m)

    def advance_positions(self, command: np.ndarray, duration_s: float) -> np.ndarray:
        """Like ``advance``, but returns only the (north, east) positions at every fine step."""
        return self.advance(command, duration_s)[:, :2]

    def step_model(self, duration_s: float) -> int:
        """Fly ``duration_s`` under the last command (the model is the integration itself); returns the RK4 steps."""
        return len(self.advance(self._last_command, duration_s)) - 1

    def snapshot(self) -> AircraftSnapshot:
        """The state as telemetry shows it: level flight, yaw rate and roll rate of eq. (2.1)."""
        north, east, psi, v, roll = self.state.tolist()
        wind_n, wind_e = self.wind.horizontal_ne(self.time_s)
        # ``kinematics``' yaw and roll rates, on floats (the same operations, the same bits: the bridge takes a
        # snapshot of every aircraft every frame, and the arrays were 13.8 % of a 20-aircraft world's instructions);
        # the speed is > 0 in every state the plant reaches (``checked_initial_state``, and it lags a command that is)
        turn_rate = GRAVITY_M_S2 * math.tan(roll) / v if v > 0 else 0.0
        roll_rate = (float(self._last_command[1]) - roll) / self.params.alpha_roll_s
        return AircraftSnapshot(
            north_m=north, east_m=east, altitude_m=self.altitude_m, roll_rad=roll, pitch_rad=0.0,
            yaw_rad=psi % (2.0 * math.pi), roll_rate_rad_s=roll_rate, pitch_rate_rad_s=0.0,
            yaw_rate_rad_s=turn_rate * math.cos(roll), airspeed_m_s=v,
            velocity_north_m_s=v * math.cos(psi) + wind_n, velocity_east_m_s=v * math.sin(psi) + wind_e,
            velocity_down_m_s=-self._climb_rate_m_s,
            throttle=0.0,  # no engine in eq. (2.1)
        )
