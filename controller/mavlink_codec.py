"""The agent's one door to pymavlink: MAVLink 2 and the ardupilotmega dialect, fixed at import.

pymavlink's ``mavutil`` chooses the protocol version process-wide from the environment and
flips it on the first v2 frame it sees (../shared/MAVLINK.md). This module sets MAVLink 2
before ``mavutil`` is first imported; everything of the agent that speaks MAVLink imports
``mavutil`` and ``mavlink`` from here.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

__all__ = ["mavutil", "mavlink", "ONBOARD_COMPONENT", "new_codec"]

ONBOARD_COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
"""The agent speaks as its vehicle's companion computer: the vehicle's system id, component 191."""


def new_codec(system_id: int, component_id: int = ONBOARD_COMPONENT) -> "mavlink.MAVLink":
    codec = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    codec.robust_parsing = True
    return codec
