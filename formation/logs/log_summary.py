"""What reading one log gave: its vehicles, and the one line a log tool prints about it."""

from __future__ import annotations

from dataclasses import dataclass, field

from formation.logs.vehicle_series import VehicleSeries

__all__ = ["LogError", "LogSummary", "FlightLog"]


class LogError(ValueError):
    """A file no reader can use (unknown format, empty, damaged beyond reading); the message names the file."""


@dataclass
class LogSummary:
    """The counts of one log, whatever its format."""

    path: str
    format: str
    """``tlog``, ``DataFlash`` or ``ULog``."""
    messages: int = 0
    """Messages decoded (of every kind for DataFlash and ULog; of the kinds the tools read for a tlog)."""
    kinds: int = 0
    """Distinct message kinds among them."""
    detail: str = ""
    """What the format adds (MAVLink 1 / 2 counts, the firmware)."""
    skipped: list[str] = field(default_factory=list)
    """What was skipped and why, one phrase each; empty when nothing was."""
    systems: str = ""
    """The systems heard (``1:1 (1234)`` per system and component), or the vehicle of a one-vehicle log."""
    counts: dict = field(default_factory=dict)
    """Format-specific counts for metrics.json (a tlog's unknown ids, bad CRCs, skipped bytes...)."""

    def line(self, vehicles: dict[int, VehicleSeries]) -> str:
        """One line: format, messages and kinds, time base and modes of each vehicle, skips, systems, airborne time."""
        parts = [f"{self.format}{f' ({self.detail})' if self.detail else ''}: {self.messages} messages of "
                 f"{self.kinds} kinds"]
        for v in vehicles.values():
            span = v.time_span_s()
            if span is None:
                continue
            modes = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in v.mode_durations()) or "none logged"
            parts.append(f"system {v.system_id} ({v.kind}): time {span[0]:.1f}-{span[1]:.1f} s "
                         f"({span[1] - span[0]:.1f} s), modes {modes}, airborne {v.airborne_time_s():.1f} s")
        parts.append("skipped: " + (", ".join(self.skipped) if self.skipped else "nothing"))
        if self.systems:
            parts.append(f"systems {self.systems}")
        return f"{self.path}: " + "; ".join(parts)


@dataclass
class FlightLog:
    """One log read: its vehicles by system id, and its summary."""

    vehicles: dict[int, VehicleSeries]
    summary: LogSummary
    text: str | None = None
    """The summary line, once made (``line()``)."""

    def line(self) -> str:
        """The summary line of this log, made on the first call (later merges of its vehicles do not change it)."""
        if self.text is None:
            self.text = self.summary.line(self.vehicles)
        return self.text
