"""A UDP link's messages in the order they came, some of them decoded without pymavlink's parser.

An agent asking for its vehicle's ADS-B reports gets N - 1 ADSB_VEHICLE messages a report,
most of what it reads when many aircraft fly. pymavlink parses a UDP link a message per call:
a ``recvfrom`` tried for each, the frame copied into its buffer byte run by byte run, a header
object, the CRC byte by byte, the message's ``__init__``, then ``mavutil``'s bookkeeping (25 us
a message on this project's machines). ``LightReader`` reads each datagram whole (through
``mavutil``'s own ``recv``, which keeps its client addresses), walks its frames, and decodes the
messages asked for (``light_ids``) with the dialect's own layout: the CRC checked on a view,
the payload unpacked in one call, a ``LightMessage`` that reads like pymavlink's (its fields,
``get_type``, ``get_srcSystem``...). Every other frame goes to pymavlink's parser as before,
and so does the whole datagram when anything in it is not an intact MAVLink 2 frame (a signed
or damaged one, a truncated tail, MAVLink 1, an unknown message) or the parser holds a partial
frame. The intact messages come out the same and in the same order as from ``mavutil``'s UDP
link (tested on 150 random mixes of clean and spoilt datagrams); of damaged bytes pymavlink
makes BAD_DATA and UNKNOWN messages as it resynchronises, and where it cuts them depends on
how its input was cut (``mavutil`` feeds it a message's worth at a time), so those may be
split differently. A link with signing on is read by pymavlink alone (an unsigned frame must
be refused there).
"""

from __future__ import annotations

import collections
import time

from mavlink.connection import mavutil
from mavlink.dialect import FRAME_HEADER, intact_frames, mavlink

__all__ = ["LightMessage", "LightReader"]

_HEADER_LEN = FRAME_HEADER.size


class LightMessage:
    """A message's fields (attributes named as pymavlink names them; char arrays as text) and its header."""

    __slots__ = ("__dict__", "_layout", "_header")

    def get_type(self) -> str:
        """The message's name (``ADSB_VEHICLE``)."""
        return self._layout.name

    def get_srcSystem(self) -> int:  # noqa: N802 (pymavlink's names)
        """The sender's system id."""
        return self._header[5]

    def get_srcComponent(self) -> int:  # noqa: N802
        """The sender's component id."""
        return self._header[6]

    def get_seq(self) -> int:
        """The frame's sequence number."""
        return self._header[4]

    def to_dict(self) -> dict:
        """The fields by name, with ``mavpackettype``, as pymavlink's ``to_dict``."""
        return {"mavpackettype": self._layout.name, **self.__dict__}


class _Layout:
    """How one message type's payload reads: its struct, the field names in wire order, the text fields."""

    __slots__ = ("name", "unpacker", "size", "names", "texts", "zeros")

    def __init__(self, cls) -> None:
        if sum(cls.lengths) != len(cls.lengths):
            raise ValueError(f"{cls.msgname}: messages with numeric arrays are not decoded lightly")
        self.name = cls.msgname
        self.unpacker = cls.unpacker
        self.size = cls.unpacker.size
        self.names = tuple(cls.ordered_fieldnames)
        self.texts = tuple(name for name, length in zip(cls.ordered_fieldnames, cls.array_lengths) if length)
        self.zeros = bytes(self.size)

    def decode(self, frame: memoryview, header: tuple) -> LightMessage:
        """The message of ``frame`` (a whole unsigned MAVLink 2 frame, its CRC checked), ``header`` unpacked."""
        length, size = header[1], self.size
        if length >= size:
            values = self.unpacker.unpack_from(frame, _HEADER_LEN)  # (a longer payload: its first ``size`` bytes)
        else:  # MAVLink 2 trims trailing zeros: put them back
            values = self.unpacker.unpack(bytes(frame[_HEADER_LEN:_HEADER_LEN + length]) + self.zeros[length:])
        fields = dict(zip(self.names, values))
        for name in self.texts:  # as pymavlink: up to the first NUL, ASCII
            fields[name] = fields[name].split(b"\0", 1)[0].decode("ascii", errors="replace")
        msg = LightMessage()
        msg.__dict__ = fields
        msg._layout, msg._header = self, header
        return msg


class LightReader:
    """``conn``'s messages (a ``mavutil`` connection), with those of ``light_ids`` decoded lightly over UDP."""

    def __init__(self, conn, light_ids) -> None:
        self.conn = conn
        self._layouts = {i: _Layout(mavlink.mavlink_map[i]) for i in light_ids}
        self._waiting: collections.deque = collections.deque()
        self._udp = isinstance(conn, mavutil.mavudp)
        self.light = 0
        """Messages decoded lightly so far."""

    def recv_match(self, type=None, blocking: bool = False, timeout: float | None = None):  # noqa: A002 (mavutil's)
        """The next message (of ``type``: a name or a collection of names), as ``mavutil``'s ``recv_match``: messages
        of other types are passed over; None when nothing is waiting (or, ``blocking``, after ``timeout``)."""
        if not self._udp or self.conn.mav.signing.secret_key is not None:
            return self.conn.recv_match(type=type, blocking=blocking, timeout=timeout)
        if isinstance(type, str):
            type = (type,)  # noqa: A001
        end = None if timeout is None else time.monotonic() + timeout
        waiting = self._waiting
        while True:
            while waiting:
                msg = waiting.popleft()
                if type is None or msg.get_type() in type:
                    return msg
            data = self.conn.recv()
            if data:
                if self.conn.first_byte:  # as mavutil's UDP link: the protocol version from the first byte
                    self.conn.auto_mavlink_version(data)
                self._take(data)
                continue
            if not blocking:
                return None
            left = 0.05 if end is None else end - time.monotonic()
            if left <= 0:
                return None
            self.conn.select(left)  # one wake-up: when a datagram comes, or at the timeout

    def _take(self, data: bytes) -> None:
        """The messages of one datagram, in order, into the waiting queue."""
        view = memoryview(data)
        frames = intact_frames(view)
        if frames is None or self.conn.mav.buf_len() > 0:
            self._parsed(data)
            return
        start_other = None  # the first byte of a run of frames for pymavlink
        for start, end, header in frames:
            layout = self._layouts.get(header[7] | header[8] << 16)
            if layout is None:
                if start_other is None:
                    start_other = start
                continue
            if start_other is not None:
                self._parsed(data[start_other:start])
                start_other = None
            self._count(header)
            self._waiting.append(layout.decode(view[start:end], header))
        if start_other is not None:
            self._parsed(data[start_other:])

    def _parsed(self, data: bytes) -> None:
        """pymavlink's messages of ``data``, each through ``mavutil``'s bookkeeping, as its UDP link reads them."""
        conn = self.conn
        for msg in conn.mav.parse_buffer(data) or ():
            conn.post_message(msg)
            self._waiting.append(msg)

    def _count(self, header: tuple) -> None:
        """``mavutil``'s count of messages and of frames lost (gaps in a sender's sequence numbers)."""
        conn = self.conn
        seq, sender = header[4], (header[5], header[6])
        last = conn.last_seq.get(sender)
        if last is not None and seq != (last + 1) % 256:
            conn.mav_loss += (seq - last - 1) % 256
        conn.last_seq[sender] = seq
        conn.mav_count += 1
        self.light += 1
