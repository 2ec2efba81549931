"""Outer-loop distributed NMPC for one aircraft of the formation (the paper's Section 3).

Never imports ``sim`` or ``bridge``: this package must fly a real aircraft. It needs only
the standard library, numpy, casadi and the shared ``mission`` package.

One step::

    nmpc = FormationNmpc(NmpcSettings(), mission)
    step = nmpc.step(t_s, VehicleState(...), neighbours)
    step.airspeed_cmd_m_s, step.roll_cmd_rad
"""

from importlib import import_module

_WHERE = {
    "FormationNmpc": "controller.nmpc",
    "NmpcStep": "controller.nmpc",
    "ProblemCache": "controller.problem",
    "NmpcSettings": "controller.settings",
    "CommandLimits": "controller.settings",
    "CostWeights": "controller.settings",
    "SafetySettings": "controller.settings",
    "VehicleMission": "controller.vehicle_mission",
    "VehicleState": "controller.state",
    "NeighbourPrediction": "controller.neighbours",
}
"""Where each name of the package lives: imported on first use (PEP 562), so that a process reading only the
settings (the bridge, a MAVLink run's command) does not import casadi (490 million instructions of the bridge's start)."""

__all__ = list(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'controller' has no attribute {name!r}")
    value = getattr(import_module(_WHERE[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
