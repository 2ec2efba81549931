"""The one place where pymavlink is configured: MAVLink 2, the ardupilotmega dialect, signing.

pymavlink's ``mavutil`` keeps the dialect and the protocol version in process-wide state and
flips it on the first v2 frame it sees (MAVLINK.md). The bridge never uses ``mavutil``: each
endpoint owns a ``MAVLink`` codec object of the v2.0 ardupilotmega dialect, which encodes to
bytes and parses bytes, with its own signing state.
"""

from __future__ import annotations

import hashlib
import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["mavlink", "AUTOPILOT_COMPONENT", "SIGNING_EPOCH_UNIX_S", "new_codec", "enable_signing",
           "refusal_reason", "quaternion_to_euler", "euler_to_quaternion"]

AUTOPILOT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1
SIGNING_EPOCH_UNIX_S = 1420070400  # MAVLink 2 signing timestamps count 10 us units from 2015-01-01
_SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN


def new_codec(system_id: int, component_id: int = AUTOPILOT_COMPONENT) -> "mavlink.MAVLink":
    """A MAVLink 2 codec that encodes as (system_id, component_id) and parses robustly.

    Robust parsing turns garbage into ``MAVLink_bad_data`` messages instead of exceptions.
    """
    if not 1 <= system_id <= 255:
        raise ValueError(f"system id must be in 1..255, got {system_id}")
    codec = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    codec.robust_parsing = True
    return codec


def enable_signing(codec: "mavlink.MAVLink", key: bytes, *, link_id: int = 0,
                   allow_unsigned: frozenset[int] = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})) -> None:
    """Sign every outgoing frame with ``key`` and refuse incoming frames not signed with it.

    Unsigned frames are accepted only for the message ids in ``allow_unsigned`` (RADIO_STATUS,
    as ground stations do). Time stamps must increase per stream, so a replayed frame is refused.
    """
    if len(key) != 32:
        raise ValueError(f"a MAVLink 2 signing key is 32 bytes, got {len(key)}")
    codec.signing.secret_key = key
    codec.signing.link_id = link_id
    codec.signing.sign_outgoing = True
    codec.signing.timestamp = int((time.time() - SIGNING_EPOCH_UNIX_S) * 1e5)
    codec.signing.allow_unsigned_callback = lambda _codec, msg_id: msg_id in allow_unsigned


def refusal_reason(frame: bytes, key: bytes | None) -> str:
    """Why a frame pymavlink refused with 'Invalid signature' was refused: unsigned, bad_signature or replay."""
    if key is None or len(frame) < 10 or frame[0] != mavlink.PROTOCOL_MARKER_V2:
        return "unsigned"
    if not frame[2] & mavlink.MAVLINK_IFLAG_SIGNED:
        return "unsigned"
    digest = hashlib.sha256(key + bytes(frame[:-6])).digest()[:6]
    return "replay" if digest == bytes(frame[-6:]) else "bad_signature"


def quaternion_to_euler(q) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a unit quaternion [w, x, y, z] (aerospace ZYX order)."""
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    """[w, x, y, z] of aerospace ZYX Euler angles."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
