"""Benchmark of ``formation report``: megabytes of log per minute, on a large log of any format.

A tlog smaller than the size asked for is copied end to end into a large one (a tlog is a
sequence of records, so copies make a valid log). DataFlash and ULog files are measured as they
are (copies of those would run their clocks backwards): make one of the size wanted.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path
from typing import TextIO

from formation.logs.log_reader import log_format
from formation.logs.report import report

__all__ = ["bench_report", "decode_every_message"]


def decode_every_message(path: Path, fmt: str) -> int:
    """Decode every message of the log ``path`` (format ``fmt``) with the format's own reader; the count."""
    if fmt == "tlog":
        from mavlink.tlog import read_tlog

        records, _ = read_tlog(path)
        return len(records)
    if fmt == "DataFlash":
        from mavlink.dataflash import open_dataflash

        with open_dataflash(path) as log:
            return sum(1 for _ in log.messages())
    from pyulog import ULog

    return sum(len(d.data["timestamp"]) for d in ULog(str(path)).data_list)


def _large_log(log: Path, fmt: str, target_mb: float, folder: Path) -> tuple[Path, int]:
    """The log to measure and the copies of ``log`` it holds: copies of a tlog up to ``target_mb``, else ``log``."""
    size = log.stat().st_size
    copies = max(1, int(round(target_mb * 1e6 / size))) if fmt == "tlog" else 1
    if copies == 1:
        return log, 1
    big = folder / f"big{log.suffix}"
    with open(big, "wb") as out:
        for _ in range(copies):
            with open(log, "rb") as src:
                shutil.copyfileobj(src, out)
    return big, copies


def bench_report(log: Path, target_mb: float, stream: TextIO) -> dict:
    """Time decoding every message and the whole ``report`` on about ``target_mb`` MB of ``log``.

    Prints one line of figures to ``stream`` and returns them: the format, the copies, the
    size (MB), both times (s) and both rates (MB of log per minute).
    """
    fmt = log_format(log)
    with tempfile.TemporaryDirectory(prefix="formation-bench-report-") as tmp:
        big, copies = _large_log(log, fmt, target_mb, Path(tmp))
        size_mb = big.stat().st_size / 1e6
        start = time.perf_counter()
        messages = decode_every_message(big, fmt)
        parse_s = time.perf_counter() - start
        start = time.perf_counter()
        report([big], None, Path(tmp) / "out")
        report_s = time.perf_counter() - start
    figures = {"format": fmt, "copies": copies, "size_mb": size_mb, "messages": messages, "read_all_s": parse_s,
               "report_s": report_s, "read_all_mb_per_min": size_mb / parse_s * 60,
               "report_mb_per_min": size_mb / report_s * 60}
    what = f"{copies} copies of {log.name}" if copies > 1 else log.name
    print(f"  {size_mb:.0f} MB {fmt} ({what}, {messages} messages): decoding every message {parse_s:.1f} s "
          f"({figures['read_all_mb_per_min']:.0f} MB/min); whole report {report_s:.1f} s "
          f"({figures['report_mb_per_min']:.0f} MB/min)", file=stream, flush=True)
    return figures
