"""Benchmark of ``formation report``: megabytes of tlog per minute, on a large log made of copies of a real one."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import TextIO

from formation.logs.report import report
from mavlink.tlog import read_tlog

__all__ = ["bench_report"]


def bench_report(tlog: Path, target_mb: float, stream: TextIO) -> dict:
    """Time ``read_tlog`` (every message) and ``report`` on about ``target_mb`` MB of copies of ``tlog``.

    Prints one line of figures to ``stream`` and returns them: the copies, the size (MB), both
    times (s) and both rates (MB of tlog per minute).
    """
    data = tlog.read_bytes()
    copies = max(1, int(round(target_mb * 1e6 / len(data))))
    with tempfile.TemporaryDirectory(prefix="formation-bench-report-") as tmp:
        big = Path(tmp) / "big.tlog"
        with open(big, "wb") as fh:
            for _ in range(copies):
                fh.write(data)
        size_mb = big.stat().st_size / 1e6
        start = time.perf_counter()
        records, _ = read_tlog(big)
        parse_s = time.perf_counter() - start
        del records
        start = time.perf_counter()
        report([big], None, Path(tmp) / "out")
        report_s = time.perf_counter() - start
    figures = {"copies": copies, "size_mb": size_mb, "read_all_s": parse_s, "report_s": report_s,
               "read_all_mb_per_min": size_mb / parse_s * 60, "report_mb_per_min": size_mb / report_s * 60}
    print(f"  {size_mb:.0f} MB ({copies} copies of {tlog.name}): decoding every message {parse_s:.1f} s "
          f"({figures['read_all_mb_per_min']:.0f} MB/min); whole report {report_s:.1f} s "
          f"({figures['report_mb_per_min']:.0f} MB/min)", file=stream, flush=True)
    return figures
