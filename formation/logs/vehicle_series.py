"""One vehicle's flight as a log holds it, whatever the log's format: time series in SI units.

Every format reader (tlog, DataFlash, ULog) fills one ``VehicleSeries`` per vehicle; ``report``,
``identify`` and ``resim`` read only these. Each series is a list of tuples whose first element
is the time in seconds on the vehicle's own clock (time_boot_ms, TimeUS, the ULog timestamp).
Angles are in radians, speeds in m/s, latitudes and longitudes in degrees (suffixed), altitudes
in metres above mean sea level.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["AIRBORNE_SPEED_M_S", "FIXED_WING", "ROTORCRAFT", "VTOL", "UNKNOWN_VEHICLE", "VehicleSeries",
           "merge_series", "finite_rows"]

AIRBORNE_SPEED_M_S = 8.0
"""Below this airspeed an aircraft is taken to be on the ground (a parked ArduPlane reads 0-1.3 m/s)."""
FIXED_WING, ROTORCRAFT, VTOL, UNKNOWN_VEHICLE = "fixed-wing", "rotorcraft", "VTOL", "unknown"
"""The kinds of vehicle a log can say it holds."""


def finite_rows(t_s: np.ndarray, *columns) -> list:
    """(t, c1, c2, ...) tuples of the rows of these arrays whose values are all finite: a series from a log's columns."""
    stacked = np.column_stack([t_s, *columns]).astype(float)
    return [tuple(row) for row in stacked[np.isfinite(stacked).all(axis=1)].tolist()]


def _held(series: list, t_s: np.ndarray, default: float) -> np.ndarray:
    """The value (column 1) of the last sample at or before each of ``t_s`` (``default`` before the first)."""
    if not series:
        return np.full(len(t_s), default)
    a = np.asarray([sample[:2] for sample in series], dtype=float)
    idx = np.searchsorted(a[:, 0], t_s, side="right") - 1
    return np.where(idx >= 0, a[np.clip(idx, 0, None), 1], default)


@dataclass
class VehicleSeries:
    """(time_s, ...) samples of one vehicle, in time order once ``sort()`` has run."""

    system_id: int
    kind: str = UNKNOWN_VEHICLE
    """FIXED_WING, ROTORCRAFT, VTOL or UNKNOWN_VEHICLE, as the log says."""
    kind_detail: str = ""
    """The log's own word for it (``MAV_TYPE_QUADROTOR``, ``ArduPlane V4.2.3``, ``vehicle_type 1, is_vtol``)."""
    position: list = field(default_factory=list)
    """(time_s, lat_deg, lon_deg, alt_m): positions with a fix (positions before a fix are left out)."""
    position_source: str = "none"
    """The message (topic) the positions came from."""
    velocity: list = field(default_factory=list)
    """(time_s, north_m_s, east_m_s) over ground."""
    attitude: list = field(default_factory=list)
    """(time_s, roll_rad, pitch_rad, yaw_rad)."""
    airspeed: list = field(default_factory=list)
    """(time_s, airspeed_m_s) flown."""
    roll_command: list = field(default_factory=list)
    """(time_s, roll_rad) commanded, in force from time_s on."""
    roll_command_source: str = "none"
    """The message and field the roll command came from."""
    airspeed_command: list = field(default_factory=list)
    """(time_s, airspeed_m_s) commanded, in force from time_s on."""
    airspeed_command_source: str = "none"
    """The message and field the airspeed command came from."""
    modes: list = field(default_factory=list)
    """(time_s, name, automatic): the mode entered (or announced) at time_s; ``automatic`` when the autopilot,
    not a pilot, flies the fixed-wing roll and airspeed loops in it (GUIDED, AUTO, ..., PX4's missions)."""
    armed: list = field(default_factory=list)
    """(time_s, armed) where the log says."""
    landed: list = field(default_factory=list)
    """(time_s, landed): the vehicle's own judgement (ArduPlane's STAT.isFlying, PX4's vehicle_land_detected)."""
    home: tuple | None = None
    """(lat_deg, lon_deg, alt_m) of its home, if the log has one."""
    no_fix: int = 0
    """Positions left out because they were sent before a GPS fix (lat = lon = 0)."""

    def sort(self) -> "VehicleSeries":
        """Put every series in time order (stable: samples of one time keep their order); returns self."""
        for name in ("position", "velocity", "attitude", "airspeed", "roll_command", "airspeed_command", "modes",
                     "armed", "landed"):
            getattr(self, name).sort(key=lambda sample: sample[0])
        return self

    def speed_for_airborne(self) -> tuple[list, str]:
        """The (time_s, m/s) series that tells flight from ground: the airspeed, else the ground speed."""
        if self.airspeed:
            return self.airspeed, "airspeed"
        return [(t, (vn * vn + ve * ve) ** 0.5) for t, vn, ve in self.velocity], "ground speed (no airspeed logged)"

    def airborne_mask(self, t_s: np.ndarray) -> np.ndarray:
        """Whether the vehicle was flying at each of ``t_s``: at a speed (``speed_for_airborne``) of at least
        ``AIRBORNE_SPEED_M_S``, and not landed by its own judgement where the log has it, else armed where it says.

        The landed state comes first: ArduPlane's flying estimate and PX4's land detector weigh
        more than the arming switch (a simulated plane may fly GUIDED while reporting disarmed).
        """
        t_s = np.asarray(t_s, dtype=float)
        speed, _ = self.speed_for_airborne()
        fast = _held(speed, t_s, 0.0) >= AIRBORNE_SPEED_M_S
        if self.landed:
            return fast & ~_held(self.landed, t_s, 0.0).astype(bool)
        return fast & _held(self.armed, t_s, 1.0).astype(bool)

    def airborne_test(self):
        """``airborne_mask`` for one time: a function ``t_s -> bool``."""
        return lambda t_s: bool(self.airborne_mask(np.array([t_s]))[0])

    def time_span_s(self) -> tuple[float, float] | None:
        """(first, last) time of any position or attitude, or None."""
        times = [s[0] for series in (self.position, self.attitude) for s in series[:1] + series[-1:]]
        return (min(times), max(times)) if times else None

    def airborne_time_s(self, step_s: float = 0.1) -> float:
        """Seconds of the log in which the vehicle was airborne (sampled every ``step_s``)."""
        span = self.time_span_s()
        if span is None:
            return 0.0
        return float(self.airborne_mask(span[0] + np.arange(int((span[1] - span[0]) / step_s)) * step_s).sum() * step_s)

    def mode_durations(self) -> list[tuple[str, float]]:
        """(mode name, seconds) in the order flown, each stretch to the next mode or the end of the log."""
        span = self.time_span_s()
        if not self.modes or span is None:
            return []
        out: list[tuple[str, float]] = []
        for (t, name, _), nxt in zip(self.modes, self.modes[1:] + [(max(span[1], self.modes[-1][0]), None, None)]):
            if out and out[-1][0] == name:
                out[-1] = (name, out[-1][1] + nxt[0] - t)
            else:
                out.append((name, nxt[0] - t))
        return out


def merge_series(into: VehicleSeries, other: VehicleSeries) -> None:
    """Append ``other``'s samples to ``into`` (the same vehicle heard in another log); ``into.sort()`` after."""
    for name in ("position", "velocity", "attitude", "airspeed", "roll_command", "airspeed_command", "modes", "armed",
                 "landed"):
        getattr(into, name).extend(getattr(other, name))
    for name in ("roll_command_source", "airspeed_command_source"):
        if getattr(into, name) == "none":
            setattr(into, name, getattr(other, name))
    if into.kind == UNKNOWN_VEHICLE:
        into.kind, into.kind_detail = other.kind, other.kind_detail
    into.home = into.home or other.home
    into.no_fix += other.no_fix
