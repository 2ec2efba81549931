"""pymavlink's ``mavutil`` (connections: udpin, udpout, tcp, tlogs), fixed at MAVLink 2.

``mavutil`` chooses the protocol version process-wide from the environment and flips it on
the first v2 frame it sees (../shared/MAVLINK.md). This module sets MAVLink 2 before
``mavutil`` is first imported; everything of the project that opens a ``mavutil``
connection imports it from here.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402

__all__ = ["mavutil"]
