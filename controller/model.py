"""The paper's aircraft model, eq. (2.1), as named casadi Functions.

State ``[north_m, east_m, psi_rad, v_m_s, roll_rad]`` (NED, PAPER_NOTES), control
``[v_cmd_m_s, roll_cmd_rad]``, wind ``[north_m_s, east_m_s]`` (the air mass's velocity). The
roll loop uses alpha_roll (the paper's alpha_gamma). In wind the model flies the wind
triangle: psi and v are the air-relative course and the airspeed, the position moves with
the air velocity plus the wind (docs/weather.md); in still air it is eq. (2.1) as written.
"""

from __future__ import annotations

import casadi as ca

from mission.physics import GRAVITY_M_S2

__all__ = ["STATE_NAMES", "CONTROL_NAMES", "model_function", "discrete_model_function"]

STATE_NAMES = ("north_m", "east_m", "psi_rad", "v_m_s", "roll_rad")
CONTROL_NAMES = ("v_cmd_m_s", "roll_cmd_rad")


def _xdot(x, u, w, alpha_v_s: float, alpha_roll_s: float, m=None):
    """Eq. (2.1) in the wind w; with the correction m = [eta, alpha_v, offset] (``controller.model_error``)
    the heading rate is eta g tan(roll) / v and the airspeed follows v_cmd + offset with the lag alpha_v."""
    psi, v, roll = x[2], x[3], x[4]
    turn = GRAVITY_M_S2 * ca.tan(roll) / v
    speed = (u[0] - v) / alpha_v_s
    if m is not None:
        turn = m[0] * turn
        speed = (u[0] + m[2] - v) / m[1]
    return ca.vertcat(
        v * ca.cos(psi) + w[0],
        v * ca.sin(psi) + w[1],
        turn,
        speed,
        (u[1] - roll) / alpha_roll_s,
    )


def _check_time_constants(alpha_v_s: float, alpha_roll_s: float) -> None:
    if not (alpha_v_s > 0 and alpha_roll_s > 0):
        raise ValueError(f"time constants must be > 0, got alpha_v_s={alpha_v_s}, alpha_roll_s={alpha_roll_s}")


def model_function(alpha_v_s: float, alpha_roll_s: float) -> ca.Function:
    """Continuous dynamics ``uav_model(x, u, w) -> xdot`` of eq. (2.1) in the wind ``w``."""
    _check_time_constants(alpha_v_s, alpha_roll_s)
    x = ca.SX.sym("x", 5)
    u = ca.SX.sym("u", 2)
    w = ca.SX.sym("w", 2)
    return ca.Function(
        "uav_model", [x, u, w], [_xdot(x, u, w, alpha_v_s, alpha_roll_s)], ["x", "u", "w"], ["xdot"]
    )


def discrete_model_function(
    alpha_v_s: float, alpha_roll_s: float, sample_time_s: float, substeps: int = 2, corrected: bool = False
) -> ca.Function:
    """``uav_step(x, u, w) -> x_next``: eq. (2.5), RK4 over one sample with the command and the wind held.

    ``corrected``: ``uav_step(x, u, w, m) -> x_next``, the model with the correction m = [eta, alpha_v,
    offset] of ``controller.model_error`` (which replaces ``alpha_v_s``).
    """
    if not sample_time_s > 0 or substeps < 1:
        raise ValueError(f"need sample_time_s > 0 and substeps >= 1, got {sample_time_s}, {substeps}")
    _check_time_constants(alpha_v_s, alpha_roll_s)
    x = ca.SX.sym("x", 5)
    u = ca.SX.sym("u", 2)
    w = ca.SX.sym("w", 2)
    m = ca.SX.sym("m", 3) if corrected else None
    f = ca.Function("uav_model", [x, u, w] + ([m] if corrected else []),
                    [_xdot(x, u, w, alpha_v_s, alpha_roll_s, m)])
    args = (u, w) + ((m,) if corrected else ())
    h = sample_time_s / substeps
    xk = x
    for _ in range(substeps):
        k1 = f(xk, *args)
        k2 = f(xk + h / 2 * k1, *args)
        k3 = f(xk + h / 2 * k2, *args)
        k4 = f(xk + h * k3, *args)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if corrected:
        return ca.Function("uav_step", [x, u, w, m], [xk], ["x", "u", "w", "m"], ["x_next"])
    return ca.Function("uav_step", [x, u, w], [xk], ["x", "u", "w"], ["x_next"])
