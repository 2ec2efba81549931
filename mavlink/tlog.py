""".tlog files: writing them, and reading them as they come from the field.

A tlog is a sequence of records: an 8-byte big-endian time stamp (microseconds since the
Unix epoch), then one raw MAVLink frame. It is the format pymavlink, mavlogdump.py and
MAVExplorer read.

Real logs also hold frames of unknown message ids, frames with a bad CRC, bytes that are no
record at all, and a last record cut short. The reader decodes what it can, skips the rest,
and counts every kind of skip, so that a report can say how much of a log it used. After a
damaged record it resynchronises on the next position that looks like a record: a MAVLink
start byte 8 bytes on, and a time stamp within a day of the last good one.
"""

from __future__ import annotations

import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from mavlink.dialect import mavlink

__all__ = ["TlogWriter", "TlogRecord", "TlogStats", "TlogError", "read_tlog"]

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends frames to a .tlog file; every record is flushed at ``flush()`` and at ``close()``."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self.records = 0

    def write(self, time_unix_us: int, frame: bytes) -> None:
        self._file.write(_STAMP.pack(int(time_unix_us)))
        self._file.write(frame)
        self.records += 1

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "TlogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_V1, _V2 = 0xFE, 0xFD
_DAY_US = 86_400 * 1_000_000


class TlogError(ValueError):
    """A file that holds no MAVLink at all (empty, or not a tlog)."""


@dataclass(frozen=True)
class TlogRecord:
    time_us: int
    message: object
    """A pymavlink message (use ``get_type()``, ``get_srcSystem()``, fields); None for an unknown id."""
    frame: bytes = b""
    """The raw frame, as logged (only with ``read_tlog(..., keep_frames=True)``)."""


@dataclass
class TlogStats:
    path: str
    bytes: int = 0
    records: int = 0
    decoded: int = 0
    mavlink1: int = 0
    mavlink2: int = 0
    signed: int = 0
    unknown_ids: int = 0
    bad_crc: int = 0
    skipped_bytes: int = 0
    truncated_tail_bytes: int = 0
    not_wanted: int = 0
    """Intact frames of types the caller did not ask for (not decoded)."""
    systems: Counter = field(default_factory=Counter)
    """(system id, component id) -> decoded frames."""

    def summary(self) -> str:
        parts = [f"{self.decoded} messages decoded ({self.mavlink1} MAVLink 1, {self.mavlink2} MAVLink 2)"]
        skipped = []
        if self.unknown_ids:
            skipped.append(f"{self.unknown_ids} of unknown message ids")
        if self.bad_crc:
            skipped.append(f"{self.bad_crc} with a bad CRC")
        if self.skipped_bytes:
            skipped.append(f"{self.skipped_bytes} bytes that were no record")
        if self.truncated_tail_bytes:
            skipped.append(f"a last record cut short ({self.truncated_tail_bytes} bytes)")
        parts.append("skipped: " + (", ".join(skipped) if skipped else "nothing"))
        systems = ", ".join(f"{s}:{c} ({n})" for (s, c), n in sorted(self.systems.items()))
        return f"{self.path}: " + "; ".join(parts) + f"; systems {systems or 'none'}"


def _frame_length(data: bytes, j: int) -> int | None:
    """Length of the frame starting at ``j`` from its header, or None if no frame starts there."""
    if j + 3 > len(data):
        return None
    magic, payload = data[j], data[j + 1]
    if magic == _V2:
        return 12 + payload + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if data[j + 2] & mavlink.MAVLINK_IFLAG_SIGNED else 0)
    if magic == _V1:
        return 8 + payload
    return None


def _resync(data: bytes, start: int, last_us: int | None) -> int:
    """The next offset >= start that looks like a record, or len(data)."""
    n = len(data)
    i = start
    while i + 9 <= n:
        if data[i + 8] in (_V1, _V2):
            stamp = int.from_bytes(data[i:i + 8], "big")
            if last_us is None or abs(stamp - last_us) < _DAY_US:
                return i
        i += 1
    return n


def read_tlog(path: str | Path, types: set[str] | None = None,
              keep_frames: bool = False) -> tuple[list[TlogRecord], TlogStats]:
    """Every decodable message of ``path`` in file order (only ``types`` if given), and what was skipped.

    Frames of other types are stepped over without being decoded (counted as ``not_wanted``).
    With ``keep_frames``, records also keep their raw frame, and intact frames of unknown
    message ids are returned too (message None), as a replay needs them.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TlogError(f"{path}: cannot read: {exc.strerror}") from None
    stats = TlogStats(str(path), bytes=len(data))
    if not data:
        raise TlogError(f"{path}: empty file, no MAVLink in it")
    codec = mavlink.MAVLink(None)
    wanted_ids = None
    if types is not None:
        by_name = {cls.msgname: mid for mid, cls in mavlink.mavlink_map.items()}
        unknown = sorted(set(types) - set(by_name))
        if unknown:
            raise ValueError(f"unknown MAVLink message names: {unknown}")
        wanted_ids = {by_name[t] for t in types}
    out: list[TlogRecord] = []
    i, n, last_us = 0, len(data), None
    while i < n:
        if i + 8 >= n:
            stats.truncated_tail_bytes += n - i
            break
        j = i + 8
        if j + 3 > n and data[j] in (_V1, _V2):  # a stamp and the start of a frame, then the end of the file
            stats.truncated_tail_bytes += n - i
            break
        length = _frame_length(data, j)
        stamp = int.from_bytes(data[i:j], "big")
        plausible = last_us is None or abs(stamp - last_us) < _DAY_US
        if length is None or not plausible:
            nxt = _resync(data, i + 1, last_us)
            stats.skipped_bytes += nxt - i
            i = nxt
            continue
        if j + length > n:
            stats.truncated_tail_bytes += n - i
            break
        stats.records += 1
        frame = bytearray(data[j:j + length])
        if wanted_ids is not None:
            msg_id = frame[5] if frame[0] == _V1 else frame[7] | (frame[8] << 8) | (frame[9] << 16)
            if msg_id not in wanted_ids:
                last_us = stamp
                i = j + length
                stats.not_wanted += 1
                continue
        try:
            msg = codec.decode(frame)
        except mavlink.MAVError:  # bad CRC or length: a record may start inside it, so resynchronise
            stats.bad_crc += 1
            nxt = _resync(data, i + 1, last_us)
            stats.skipped_bytes += nxt - i
            i = nxt
            continue
        last_us = stamp
        i = j + length
        if isinstance(msg, mavlink.MAVLink_unknown):
            stats.unknown_ids += 1
            if keep_frames:
                out.append(TlogRecord(stamp, None, bytes(frame)))
            continue
        stats.decoded += 1
        if frame[0] == _V2:
            stats.mavlink2 += 1
            stats.signed += bool(frame[2] & mavlink.MAVLINK_IFLAG_SIGNED)
        else:
            stats.mavlink1 += 1
        stats.systems[(msg.get_srcSystem(), msg.get_srcComponent())] += 1
        out.append(TlogRecord(stamp, msg, bytes(frame) if keep_frames else b""))
    if stats.decoded == 0 and stats.not_wanted == 0:
        raise TlogError(f"{path}: no MAVLink message could be decoded ({stats.bytes} bytes; "
                        f"{stats.skipped_bytes} skipped, {stats.bad_crc} bad frames)")
    return out, stats
