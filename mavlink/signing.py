"""MAVLink 2 signing: keys as users write them, a codec's set-up, and why a frame was refused.

Shared by the simulated vehicles and the agents, so that both sides agree on the key.
"""

from __future__ import annotations

import hashlib
import time

from mavlink.dialect import mavlink

__all__ = ["SIGNING_EPOCH_UNIX_S", "enable_signing", "refusal_reason"]

SIGNING_EPOCH_UNIX_S = 1420070400
"""MAVLink 2 signing timestamps count 10 us units from 2015-01-01."""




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
