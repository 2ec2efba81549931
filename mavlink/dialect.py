"""The MAVLink 2 ardupilotmega dialect, and codec objects that encode and parse without ``mavutil``.

pymavlink's ``mavutil`` keeps the dialect and the protocol version in process-wide state
and flips it on the first v2 frame it sees (../shared/MAVLINK.md). A codec made here is a
``MAVLink`` object of the v2.0 ardupilotmega dialect: it encodes to bytes and parses bytes,
with its own signing state, whatever ``mavutil`` does elsewhere in the process.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.generator import mavcrc

__all__ = ["mavlink", "AUTOPILOT_COMPONENT", "ONBOARD_COMPONENT", "GCS_SYSTEM", "GCS_COMPONENT", "new_codec",
           "reset_parser", "message_name", "frame_crc", "FRAME_HEADER", "FRAME_CRC", "intact_frames"]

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


FRAME_HEADER = struct.Struct("<BBBBBBBHB")
"""A MAVLink 2 frame's header: magic, payload length, incompat and compat flags, seq, system, component, message id
(its low 16 bits, then its high 8)."""
FRAME_CRC = struct.Struct("<H")
"""The CRC after a frame's payload."""


def intact_frames(data: memoryview) -> list | None:
    """(start, end, header) of each frame of ``data`` (``FRAME_HEADER`` unpacked); None unless ``data`` is nothing but
    whole unsigned MAVLink 2 frames of known messages, every CRC right. pymavlink reads such frames one by one,
    however the bytes around them are cut; a damaged frame it may resynchronise across, into the next one."""
    frames = []
    at, size = 0, len(data)
    known = mavlink.mavlink_map
    while at < size:
        if size - at < FRAME_HEADER.size + 2:
            return None
        header = FRAME_HEADER.unpack_from(data, at)
        end = at + FRAME_HEADER.size + header[1] + 2
        kind = known.get(header[7] | header[8] << 16)
        if header[0] != mavlink.PROTOCOL_MARKER_V2 or header[2] != 0 or end > size or kind is None:
            return None
        if FRAME_CRC.unpack_from(data, end - 2)[0] != frame_crc(data[at + 1:end - 2], bytes((kind.crc_extra,))):
            return None
        frames.append((at, end, header))
        at = end
    return frames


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
