"""One message sent by many systems: its payload packed once, each sender's frame only headed and checked anew.

A vehicle's ADS-B receiver reports every other aircraft: with N vehicles, N - 1 ADSB_VEHICLE
messages a report, the same fields whoever sends them. pymavlink packs a message anew for
each sender (the fields into a payload, a header object, the CRC byte by byte). A
``SharedMessage`` packs its payload with the first sender's codec and frames it for the others
with their sequence number, system and component: the same bytes as pymavlink's ``pack``
(tested), a header and a CRC instead of the whole message. A signing codec, or MAVLink 1,
gets pymavlink's own ``pack`` (a signature covers the sender's link id and time stamp).
"""

from __future__ import annotations

from mavlink.dialect import FRAME_CRC, FRAME_HEADER, frame_crc, mavlink

__all__ = ["SharedMessage"]


class SharedMessage:
    """A pymavlink message packed for any number of senders (``pack``); its fields read through it."""

    __slots__ = ("message", "_payload", "_crc_extra")

    def __init__(self, message: "mavlink.MAVLink_message") -> None:
        self.message = message
        self._payload: bytes | None = None
        self._crc_extra = bytes([message.crc_extra])

    def pack(self, codec: "mavlink.MAVLink", force_mavlink1: bool = False) -> bytes:
        """The frame ``codec`` sends: its sequence number, system and component, the shared payload."""
        if force_mavlink1 or codec.signing.sign_outgoing:
            return self.message.pack(codec, force_mavlink1=force_mavlink1)
        payload = self._payload
        if payload is None:
            frame = self.message.pack(codec)
            self._payload = frame[FRAME_HEADER.size:-FRAME_CRC.size]
            return frame
        msg_id = self.message.id
        head = bytearray(FRAME_HEADER.pack(mavlink.PROTOCOL_MARKER_V2, len(payload), 0, 0, codec.seq, codec.srcSystem,
                                           codec.srcComponent, msg_id & 0xFFFF, msg_id >> 16))
        head += payload
        head += FRAME_CRC.pack(frame_crc(memoryview(head)[1:], self._crc_extra))
        return bytes(head)

    def __getattr__(self, name: str):
        return getattr(self.message, name)
