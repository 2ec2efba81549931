"""One entry to every log format the tools read: tlog, ArduPilot DataFlash (.bin), PX4 ULog (.ulg).

The format is told by the file's first bytes (a DataFlash FMT header, the ULog magic, a tlog
record: an 8-byte stamp then a MAVLink start byte), else by its extension. Every reader returns
a ``FlightLog`` (vehicles as ``VehicleSeries``, and a ``LogSummary``), so ``report``,
``identify`` and ``resim`` never see the format. A file no reader can use is refused with
``LogError``, one line that names the file; the readers' own exceptions never get out.
"""

from __future__ import annotations

from pathlib import Path

from formation.logs.dataflash_source import DATAFLASH_MAGIC, read_dataflash_log
from formation.logs.log_summary import FlightLog, LogError
from formation.logs.tlog_source import read_tlog_log
from formation.logs.ulog_source import ULOG_MAGIC, read_ulog_log
from formation.logs.vehicle_series import VehicleSeries, merge_series

__all__ = ["LOG_SUFFIXES", "log_format", "read_log", "read_logs"]

_READERS = {"tlog": read_tlog_log, "DataFlash": read_dataflash_log, "ULog": read_ulog_log}
LOG_SUFFIXES = {".tlog": "tlog", ".bin": "DataFlash", ".ulg": "ULog"}
"""The extensions of each format, for files whose first bytes do not tell."""
_MAVLINK_STARTS = (0xFE, 0xFD)


def log_format(path: Path) -> str:
    """``tlog``, ``DataFlash`` or ``ULog``; LogError for a file that is none of them, empty or unreadable."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not head:
        raise LogError(f"{path}: empty file, no log in it")
    if head.startswith(DATAFLASH_MAGIC):
        return "DataFlash"
    if head.startswith(ULOG_MAGIC):
        return "ULog"
    if len(head) > 8 and head[8] in _MAVLINK_STARTS:
        return "tlog"
    by_suffix = LOG_SUFFIXES.get(Path(path).suffix.lower())
    if by_suffix is not None:
        return by_suffix  # damaged at its start: the reader of its kind says what it can use
    raise LogError(f"{path}: not a log of a known format (tlog, DataFlash .bin, ULog .ulg): it starts with "
                   f"{head[:8].hex(' ')}")


def read_log(path: Path) -> FlightLog:
    """The vehicles and the summary of the log ``path``, whatever its format; LogError if it cannot be used."""
    path = Path(path)
    return _READERS[log_format(path)](path)


def read_logs(paths: list[Path]) -> tuple[dict[int, VehicleSeries], list[FlightLog]]:
    """The vehicles of several logs by system id (a vehicle in several logs merged), and each log read.

    A one-vehicle log (DataFlash, ULog) whose system id another such log has already claimed gets
    the next free id, and its summary says so.
    """
    vehicles: dict[int, VehicleSeries] = {}
    logs = []
    claimed_by_single: set[int] = set()
    for path in paths:
        log = read_log(path)
        if log.summary.format != "tlog":
            for sid in [s for s in log.vehicles if s in claimed_by_single]:
                new = max(claimed_by_single | set(vehicles)) + 1
                series = log.vehicles.pop(sid)
                series.system_id = new
                log.vehicles[new] = series
                log.summary.systems += f" (system {sid} is another log's: given {new})"
            claimed_by_single |= set(log.vehicles)
        log.line()  # fixed now, before its vehicles are merged with others'
        logs.append(log)
        for sid, series in log.vehicles.items():
            if sid in vehicles:
                merge_series(vehicles[sid], series)
                vehicles[sid].sort()
            else:
                vehicles[sid] = series
    return dict(sorted(vehicles.items())), logs
