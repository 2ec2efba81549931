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
        """Append one record: ``frame`` stamped ``time_unix_us`` (microseconds since the Unix epoch)."""
        self._file.write(_STAMP.pack(int(time_unix_us)))
        self._file.write(frame)
        self.records += 1

    def flush(self) -> None:
        """Push the records written so far to the file."""
        self._file.flush()

    def close(self) -> None:
        """Flush and close the file; closing twice is harmless."""
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "TlogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_V1, _V2 = 0xFE, 0xFD
_MAGIC = (_V1, _V2)
_DAY_US = 86_400 * 1_000_000
_JUMP_US = 60 * 1_000_000
"""A stamp more than this away from the record before, while the record after is back within it, is an outlier."""


class TlogError(ValueError):
    """A file that holds no MAVLink at all (empty, or not a tlog)."""


@dataclass(frozen=True)
class TlogRecord:
    """One record of a tlog: its time stamp and the message of its frame."""

    time_us: int
    """The record's time stamp: microseconds since the Unix epoch, as the logger wrote it."""
    message: object
    """A pymavlink message (use ``get_type()``, ``get_srcSystem()``, fields); None for an unknown id."""
    frame: bytes = b""
    """The raw frame, as logged (only with ``read_tlog(..., keep_frames=True)``)."""


@dataclass
class TlogStats:
    """What ``read_tlog`` found in one file: how many records it used, and how many it skipped and why."""

    path: str
    """The file, as given to ``read_tlog``."""
    bytes: int = 0
    """Size of the file."""
    records: int = 0
    """Records with a plausible time stamp and a whole frame, whether or not the frame then decoded."""
    decoded: int = 0
    """Frames decoded into a message of a known id."""
    mavlink1: int = 0
    """Decoded frames that were MAVLink 1."""
    mavlink2: int = 0
    """Decoded frames that were MAVLink 2."""
    signed: int = 0
    """Decoded MAVLink 2 frames that carried a signature (not checked)."""
    unknown_ids: int = 0
    """Frames with a valid header of a message id the dialect does not know."""
    bad_crc: int = 0
    """Frames that did not decode (bad CRC or length); the reader resynchronised after each."""
    skipped_bytes: int = 0
    """Bytes stepped over while resynchronising: no record started there."""
    truncated_tail_bytes: int = 0
    """Bytes of a last record cut short by the end of the file."""
    not_wanted: int = 0
    """Intact frames of types the caller did not ask for (not decoded)."""
    implausible_stamps: int = 0
    """Records whose time stamp jumped away from both neighbours' (a flipped bit); given the previous stamp."""
    systems: Counter = field(default_factory=Counter)
    """(system id, component id) -> decoded frames."""

    def skipped(self) -> list[str]:
        """What was skipped and why, one phrase per kind of skip (empty when nothing was)."""
        skipped = []
        if self.unknown_ids:
            skipped.append(f"{self.unknown_ids} of unknown message ids")
        if self.bad_crc:
            skipped.append(f"{self.bad_crc} with a bad CRC")
        if self.skipped_bytes:
            skipped.append(f"{self.skipped_bytes} bytes that were no record")
        if self.truncated_tail_bytes:
            skipped.append(f"a last record cut short ({self.truncated_tail_bytes} bytes)")
        if self.implausible_stamps:
            skipped.append(f"{self.implausible_stamps} implausible time stamps (replaced by the one before)")
        return skipped

    def summary(self) -> str:
        """One line for a report: messages decoded, what was skipped and why, and the systems heard."""
        parts = [f"{self.decoded} messages decoded ({self.mavlink1} MAVLink 1, {self.mavlink2} MAVLink 2)"]
        skipped = self.skipped()
        parts.append("skipped: " + (", ".join(skipped) if skipped else "nothing"))
        systems = ", ".join(f"{s}:{c} ({n})" for (s, c), n in sorted(self.systems.items()))
        return f"{self.path}: " + "; ".join(parts) + f"; systems {systems or 'none'}"


def _next_stamp_near(data: bytes, i: int, last_us: int) -> bool:
    """Whether the record starting at ``i`` has a stamp within ``_JUMP_US`` of ``last_us`` (and a frame after it)."""
    if i + 8 >= len(data) or _frame_length(data, i + 8) is None:
        return False
    return abs(int.from_bytes(data[i:i + 8], "big") - last_us) <= _JUMP_US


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
        if data[i + 8] in _MAGIC:
            stamp = int.from_bytes(data[i:i + 8], "big")
            if last_us is None or abs(stamp - last_us) < _DAY_US:
                return i
        i += 1
    return n


def _skip_damaged(data: bytes, i: int, last_us: int | None, stats: TlogStats) -> int:
    """Step over a damaged record at ``i``: the offset of the next one, the bytes in between counted as skipped."""
    nxt = _resync(data, i + 1, last_us)
    stats.skipped_bytes += nxt - i
    return nxt


def _read_bytes(path: Path) -> bytes:
    """The whole file; TlogError if it cannot be read or is empty."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TlogError(f"{path}: cannot read: {exc.strerror}") from None
    if not data:
        raise TlogError(f"{path}: empty file, no MAVLink in it")
    return data


def _wanted_ids(types: set[str] | None) -> set[int] | None:
    """The message ids of the message names ``types`` (None: all); ValueError for a name the dialect lacks."""
    if types is None:
        return None
    by_name = {cls.msgname: mid for mid, cls in mavlink.mavlink_map.items()}
    unknown = sorted(set(types) - set(by_name))
    if unknown:
        raise ValueError(f"unknown MAVLink message names: {unknown}")
    return {by_name[t] for t in types}


def _count_decoded(stats: TlogStats, frame: bytearray, msg) -> None:
    """Count a decoded frame: its protocol version, its signature, its sender."""
    stats.decoded += 1
    if frame[0] == _V2:
        stats.mavlink2 += 1
        stats.signed += bool(frame[2] & mavlink.MAVLINK_IFLAG_SIGNED)
    else:
        stats.mavlink1 += 1
    stats.systems[(msg.get_srcSystem(), msg.get_srcComponent())] += 1


def _decode_records(data: bytes, stats: TlogStats, wanted_ids: set[int] | None,
                    keep_frames: bool) -> list[TlogRecord]:
    """The records of ``data`` in file order, counting in ``stats`` what was used and what was skipped."""
    decode = mavlink.MAVLink(None).decode
    out: list[TlogRecord] = []
    append = out.append  # bound once: this loop runs once per record of logs of millions
    i, n, last_us = 0, len(data), None
    while i < n:
        j = i + 8
        if j >= n or (j + 3 > n and data[j] in _MAGIC):  # at most a stamp and the start of a frame, then the end
            break
        length = _frame_length(data, j)
        stamp = int.from_bytes(data[i:j], "big")
        plausible = last_us is None or abs(stamp - last_us) < _DAY_US
        if length is None or not plausible:
            i = _skip_damaged(data, i, last_us, stats)
            continue
        if j + length > n:
            break
        if last_us is not None and abs(stamp - last_us) > _JUMP_US and _next_stamp_near(data, j + length, last_us):
            stats.implausible_stamps += 1
            stamp = last_us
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
            msg = decode(frame)
        except mavlink.MAVError:  # bad CRC or length: a record may start inside it, so resynchronise
            stats.bad_crc += 1
            i = _skip_damaged(data, i, last_us, stats)
            continue
        last_us = stamp
        i = j + length
        if isinstance(msg, mavlink.MAVLink_unknown):
            stats.unknown_ids += 1
            if keep_frames:
                append(TlogRecord(stamp, None, bytes(frame)))
            continue
        _count_decoded(stats, frame, msg)
        append(TlogRecord(stamp, msg, bytes(frame) if keep_frames else b""))
    stats.truncated_tail_bytes += n - i  # 0 unless the loop stopped at a last record cut short
    return out


def read_tlog(path: str | Path, types: set[str] | None = None,
              keep_frames: bool = False) -> tuple[list[TlogRecord], TlogStats]:
    """Every decodable message of ``path`` in file order (only ``types`` if given), and what was skipped.

    Frames of other types are stepped over without being decoded (counted as ``not_wanted``).
    With ``keep_frames``, records also keep their raw frame, and intact frames of unknown
    message ids are returned too (message None), as a replay needs them. Raises TlogError for
    a file that cannot be read, is empty or holds no decodable frame, and ValueError for a
    name in ``types`` that is no message of the dialect.
    """
    path = Path(path)
    data = _read_bytes(path)
    stats = TlogStats(str(path), bytes=len(data))
    out = _decode_records(data, stats, _wanted_ids(types), keep_frames)
    if stats.decoded == 0 and stats.not_wanted == 0:
        raise TlogError(f"{path}: no MAVLink message could be decoded ({stats.bytes} bytes; "
                        f"{stats.skipped_bytes} skipped, {stats.bad_crc} bad frames)")
    return out, stats
