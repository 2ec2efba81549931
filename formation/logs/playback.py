"""``formation playback``: a recorded tlog served as a live MAVLink stream, its timing scaled.

Every intact frame of the log (known and unknown message ids, MAVLink 1 and 2, signed or not)
is written as it was recorded, to any pymavlink output URL (``udpout:HOST:PORT``,
``tcpin:...``, a serial port). Frame i leaves at (t_i - t_0) / speed after the start.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, TextIO

from mavlink.connection import mavutil
from mavlink.tlog import read_tlog

__all__ = ["PlaybackResult", "playback"]


@dataclass(frozen=True)
class PlaybackResult:
    """What a playback sent."""

    frames: int
    """Frames written, over all passes."""
    passes: int
    """Whole passes through the log."""
    log_duration_s: float
    """From the log's first record to its last, by the tlog stamps."""
    wall_s: float
    """Wall time the playback took."""


def playback(path: Path, url: str, *, speed: float = 1.0, loop: bool = False, stream: TextIO | None = None,
             should_stop: Callable[[], bool] = lambda: False) -> PlaybackResult:
    """Write every intact frame of the tlog ``path`` to the pymavlink URL ``url``, timed by the log's stamps / ``speed``.

    With ``loop``, start again at the end until ``should_stop()``; it is also polled while waiting
    for a frame's time. Each pass's summary goes to ``stream`` if given. Raises ValueError for a
    speed <= 0 and TlogError for a file without MAVLink.
    """
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed}")
    records, stats = read_tlog(path, keep_frames=True)
    if stream is not None:
        print(f"  {stats.summary()}", file=stream, flush=True)
    t0 = records[0].time_us
    duration = (records[-1].time_us - t0) * 1e-6
    out = mavutil.mavlink_connection(url, input=False)
    sent = passes = 0
    start = time.perf_counter()

    def result() -> PlaybackResult:
        """What was sent so far."""
        return PlaybackResult(sent, passes, duration, time.perf_counter() - start)

    try:
        while True:
            pass_start = time.perf_counter()
            for rec in records:
                due = pass_start + (rec.time_us - t0) * 1e-6 / speed
                while (now := time.perf_counter()) < due:
                    if should_stop():
                        return result()
                    time.sleep(min(0.01, due - now))
                out.write(rec.frame)
                sent += 1
            passes += 1
            if stream is not None:
                print(f"  pass {passes}: {len(records)} frames, {duration:.1f} s of log in "
                      f"{time.perf_counter() - pass_start:.1f} s", file=stream, flush=True)
            if not loop or should_stop():
                return result()
    finally:
        out.close()
