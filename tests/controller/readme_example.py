import math

from controller import FormationNmpc, NmpcSettings, VehicleMission, VehicleState
from mission.geometry import SlotOffset
from mission.reference import ReferenceTrajectory

# The formation's reference point flies east at 150 m/s from the local origin (NED, metres).
reference = ReferenceTrajectory(north0_m=0.0, east0_m=0.0, psi0_rad=math.radians(90.0), speed_m_s=150.0)
# This UAV's slot in the arrow: 250 m right of the reference point and 144 m ahead (eq. 2.4).
mission = VehicleMission(vehicle_id=2, slot=SlotOffset(right_m=250.0, forward_m=144.0), reference=reference)
nmpc = FormationNmpc(NmpcSettings(), mission)  # the paper's N = 5, Ts = 0.5 s, Table 1 limits

# The UAV flies level on the slot's track, 1 km behind it, at the reference's speed.
state = VehicleState(north_m=-250.0, east_m=-856.0, course_rad=math.radians(90.0), airspeed_m_s=150.0, roll_rad=0.0)
step = nmpc.step(0.0, state)
print(f"{step.status}: airspeed {step.airspeed_cmd_m_s:.1f} m/s, roll {math.degrees(step.roll_cmd_rad):.1f} deg")
