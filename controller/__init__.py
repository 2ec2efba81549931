"""Outer-loop distributed NMPC for one aircraft of the formation (the paper's Section 3).

Never imports ``sim`` or ``bridge``: this package must fly a real aircraft. It needs only
the standard library, numpy, casadi and the shared ``mission`` package.

One step::

    nmpc = FormationNmpc(NmpcSettings(), mission)
    step = nmpc.step(t_s, VehicleState(...), neighbours)
    step.airspeed_cmd_m_s, step.roll_cmd_rad
"""

from controller.neighbours import NeighbourPrediction
from controller.nmpc import FormationNmpc, NmpcStep
from controller.problem import ProblemCache
from controller.settings import CommandLimits, CostWeights, NmpcSettings, SafetySettings
from controller.state import VehicleState
from controller.vehicle_mission import VehicleMission

__all__ = [
    "FormationNmpc",
    "NmpcStep",
    "ProblemCache",
    "NmpcSettings",
    "CommandLimits",
    "CostWeights",
    "SafetySettings",
    "VehicleMission",
    "VehicleState",
    "NeighbourPrediction",
]
