"""The MAVLink 2 ardupilotmega dialect, and codec objects that encode and parse without ``mavutil``.

pymavlink's ``mavutil`` keeps the dialect and the protocol version in process-wide state
and flips it on the first v2 frame it sees (../shared/MAVLINK.md). A codec made here is a
``MAVLink`` object of the v2.0 ardupilotmega dialect: it encodes to bytes and parses bytes,
with its own signing state, whatever ``mavutil`` does elsewhere in the process.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.generator import mavcrc

__all__ = ["mavlink", "AUTOPILOT_COMPONENT", "ONBOARD_COMPONENT", "GCS_SYSTEM", "GCS_COMPONENT", "new_codec",
           "reset_parser", "message_name", "frame_crc"]

AUTOPILOT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1
"""The simulated vehicle speaks as its autopilot: component 1."""
ONBOARD_COMPONENT = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
"""The agent speaks as its vehicle's companion computer: the vehicle's system id, component 191."""
GCS_SYSTEM = 255
"""The system id ground stations use (MAVProxy, Mission Planner)."""
GCS_COMPONENT = mavlink.MAV_COMP_ID_MISSIONPLANNER
"""The component id of a ground station: 190."""


def new_codec(system_id: int, component_id: int) -> "mavlink.MAVLink":
    """A MAVLink 2 codec that encodes as (system_id, component_id) and parses robustly.

    Robust parsing turns garbage into ``MAVLink_bad_data`` messages instead of exceptions.
    """
    if not 1 <= system_id <= 255:
        raise ValueError(f"system id must be in 1..255, got {system_id}")
    codec = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    codec.robust_parsing = True
    return codec


def frame_crc(frame, crc_extra: bytes) -> int:
    """The CRC a MAVLink frame carries: CRC-16/MCRF4XX of ``frame`` (any bytes-like object: the frame after its
    start byte, up to its CRC) and then of its message's ``crc_extra`` byte, as pymavlink computes it (with
    fastcrc, pymavlink's own speed-up, on a view without copying; else its ``x25crc``)."""
    if mavcrc.mcrf4xx is not None:
        return mavcrc.mcrf4xx(crc_extra, mavcrc.mcrf4xx(frame))
    return mavlink.x25crc(bytes(frame) + crc_extra).crc


def reset_parser(codec: "mavlink.MAVLink") -> None:
    """Forget a partial frame: a frame never spans UDP datagrams, so each datagram is parsed from a clean state."""
    codec.buf = bytearray()
    codec.buf_index = 0
    codec.expected_length = mavlink.HEADER_LEN_V1 + 2
    codec.have_prefix_error = False


def message_name(raw: str | bytes) -> str:
    """A fixed-length char[] field as text: bytes decoded as ASCII, trailing NULs removed."""
    text = raw if isinstance(raw, str) else raw.decode("ascii", "replace")
    return text.rstrip("\x00")
