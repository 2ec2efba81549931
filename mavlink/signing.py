"""MAVLink 2 signing: keys as users write them, a codec's set-up, and why a frame was refused.

Shared by the simulated vehicles and the agents, so that both sides agree on the key.

The check of incoming frames is the project's own (:func:`_verified_first`): pymavlink 2.4.50's
``check_signature`` stores a stream's time stamp before it checks the signature, so one forged
frame with a fake signature and the time stamp 2^48 - 1 made every later genuine frame of that
stream (system, component, link) a "replay", and it worked ahead of time on a stream not used
yet. Here the signature is verified first, and only a verified frame moves the replay state.
"""

from __future__ import annotations

import hashlib
import struct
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
    codec.check_signature = _verified_first(codec)


NEW_STREAM_SLACK = 6000 * 1000
"""A new stream's first time stamp may lag ours by one minute (in 10 us units), as MAVLink's signing spec says."""


def _verified_first(codec: "mavlink.MAVLink"):
    """``check_signature`` for ``codec``: the signature first, then the replay rule, then the state."""
    signing = codec.signing

    def check_signature(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            return False
        timestamp = struct.unpack("<Q", bytes(msgbuf[-12:-6]) + b"\0\0")[0]
        stream = (msgbuf[-13], src_system, src_component)
        last = signing.stream_timestamps.get(stream)
        if last is not None and timestamp <= last:
            return False  # a replay
        if last is None and timestamp + NEW_STREAM_SLACK < signing.timestamp:
            return False  # a new stream that starts more than a minute in the past
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True

    return check_signature


def refusal_reason(frame: bytes, key: bytes | None) -> str:
    """Why a frame pymavlink refused with 'Invalid signature' was refused: unsigned, bad_signature or replay."""
    if key is None or len(frame) < 10 or frame[0] != mavlink.PROTOCOL_MARKER_V2:
        return "unsigned"
    if not frame[2] & mavlink.MAVLINK_IFLAG_SIGNED:
        return "unsigned"
    digest = hashlib.sha256(key + bytes(frame[:-6])).digest()[:6]
    return "replay" if digest == bytes(frame[-6:]) else "bad_signature"
