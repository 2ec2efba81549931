"""Telemetry logs (.tlog): an 8-byte big-endian time stamp in microseconds since the Unix epoch,
then one raw MAVLink frame, repeated. The format pymavlink, mavlogdump.py and MAVExplorer read."""

from __future__ import annotations

import struct
from pathlib import Path

__all__ = ["TlogWriter"]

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
