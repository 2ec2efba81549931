"""``formation playback``: a recorded tlog served as a live MAVLink stream, its timing scaled.

Every intact frame of the log (known and unknown message ids, MAVLink 1 and 2, signed or not)
is written as it was recorded, to any pymavlink output URL (``udpout:HOST:PORT``,
``tcpin:...``, a serial port). Frame i leaves at (t_i - t_0) / speed after the start, except
that a gap between two records longer than ``MAX_GAP_S`` of log time is played as
``MAX_GAP_S`` and counted (``PlaybackResult.gaps_capped``): a log that paused for an hour, or a
damaged stamp the reader could not tell from a pause, does not hold the stream for hours.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, TextIO

from mavlink.connection import mavutil
from mavlink.tlog import read_tlog

__all__ = ["PlaybackResult", "playback", "MAX_GAP_S"]

MAX_GAP_S = 5.0
"""The longest gap of log time played as it was; longer ones are cut to this."""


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
    gaps_capped: int = 0
    """Gaps between records longer than ``MAX_GAP_S`` played as ``MAX_GAP_S`` (one pass's count)."""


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
    offsets, gaps_capped = _play_times(records)
    duration = (records[-1].time_us - records[0].time_us) * 1e-6
    out = mavutil.mavlink_connection(url, input=False)
    sent = passes = 0
    start = time.perf_counter()

    def result() -> PlaybackResult:
        """What was sent so far."""
        return PlaybackResult(sent, passes, duration, time.perf_counter() - start, gaps_capped)

    try:
        while True:
            pass_start = time.perf_counter()
            for rec, offset_s in zip(records, offsets):
                due = pass_start + offset_s / speed
                while (now := time.perf_counter()) < due:
                    if should_stop():
                        return result()
                    time.sleep(min(0.01, due - now))
                out.write(rec.frame)
                sent += 1
            passes += 1
            if stream is not None:
                capped = f" ({gaps_capped} gaps over {MAX_GAP_S:g} s cut to it)" if gaps_capped else ""
                print(f"  pass {passes}: {len(records)} frames, {duration:.1f} s of log{capped} in "
                      f"{time.perf_counter() - pass_start:.1f} s", file=stream, flush=True)
            if not loop or should_stop():
                return result()
    finally:
        out.close()


def _play_times(records) -> tuple[list[float], int]:
    """Each record's time from the start of a pass (s), gaps over ``MAX_GAP_S`` cut to it; and how many were cut.

    A stamp earlier than the one before is played at once (a gap of 0).
    """
    offsets, t, capped = [], 0.0, 0
    for prev, rec in zip([None, *records[:-1]], records):
        if prev is not None:
            gap = max(0.0, (rec.time_us - prev.time_us) * 1e-6)
            if gap > MAX_GAP_S:
                gap, capped = MAX_GAP_S, capped + 1
            t += gap
        offsets.append(t)
    return offsets, capped
