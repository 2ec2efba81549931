"""``formation identify``: the NMPC's first-order inner-loop model fitted to a flight log.

The log is any format ``formation.logs.log_reader`` reads (tlog, DataFlash, ULog); the
commands and responses are those of its ``VehicleSeries``. Roll: the commanded roll
(SET_ATTITUDE_TARGET sent to the vehicle or NAV_CONTROLLER_OUTPUT.nav_roll; ATT.DesRoll;
vehicle_attitude_setpoint) against the flown roll. Airspeed: the commanded airspeed (speed
commands or VFR_HUD.airspeed + aspd_error; TECS.spdem; tecs_status) against the flown airspeed.
Only the segments flown in an automatic fixed-wing mode (GUIDED and ArduPlane's AUTO, RTL,
LOITER, CIRCLE, TAKEOFF; PX4's missions, loiter, RTL, takeoff, orbit and offboard as a fixed
wing) are used, each at least 5 s long and without a gap of telemetry over 1 s, and only while
airborne (above 8 m/s of airspeed, and not landed by the vehicle's own landed state; armed, for
a log without a landed state);
QuadPlane (VTOL) modes, manual flight and the ground are not. A log in which the vehicle is
never airborne is refused as a whole (``LogIdentification.refused``). One time constant is fitted
to all segments together (each simulated from its own first sample). A fit is refused
(``LogFit.refused`` says why, and ``--write`` writes nothing) when its time constant ends at
a bound of the search or its R^2 is below ``MIN_R2``: a parked ArduPlane once gave 30.00 s
(the bound) with R^2 = -688926784.8, and that went into the scenario. A copter's log is
refused as a whole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation.identify.first_order_fit import fit_quality, golden_section_tau, simulate_first_order
from formation.logs.log_series import never_airborne, not_a_fixed_wing, read_flight

__all__ = ["Segment", "LogFit", "LogIdentification", "identify_log"]

_GRID_S = 0.1
_MIN_SEGMENT_S = 5.0
_MAX_GAP_S = 1.0
TAU_BOUNDS_S = (0.05, 30.0)
"""The time constants searched."""
MIN_R2 = 0.5
"""A fit explaining less than this share of the response's variance is refused."""


@dataclass(frozen=True)
class Segment:
    """A stretch of flight used for the fit, on the vehicle's clock (time_boot_ms in seconds)."""

    start_s: float
    end_s: float
    mode: str
    """The log's name of the mode flown (GUIDED, AUTO, AUTO_MISSION, ...)."""


@dataclass(frozen=True)
class LogFit:
    """One loop's fitted time constant (all None when no segment could be used)."""

    tau_s: float | None
    """Time constant, s."""
    rmse: float | None
    """Root-mean-square error of the fitted response, in the response's unit (rad or m/s)."""
    r2: float | None
    """1 - SSE / SST over all segments: 1 is a perfect fit."""
    segments: tuple[Segment, ...]
    """The segments fitted (all candidate segments when none could be)."""
    samples: int
    """Samples fitted, on the 10 Hz grid."""
    command_source: str
    """Where the command came from (the message and field)."""
    refused: str | None = None
    """Why the fitted value must not be used (at a bound, a poor R^2), or None."""


@dataclass(frozen=True)
class LogIdentification:
    """The roll and airspeed fits of one vehicle of a log."""

    system_id: int
    roll: LogFit
    airspeed: LogFit
    skipped: str
    """The log reader's summary line: what was decoded and what was skipped."""
    refused: str | None = None
    """Why nothing was fitted at all (the vehicle is never airborne), or None."""


def _joint_fit(pieces: list[tuple[np.ndarray, np.ndarray]], dt: float) -> tuple[float, float, float]:
    """(tau_s, rmse, R^2) of one time constant fitted to all (command, response) pieces, each from its first sample."""
    def sse(tau: float) -> float:
        """Squared error of the model with ``tau`` summed over the pieces."""
        return sum(float(np.sum((simulate_first_order(u, y[0], dt, tau) - y) ** 2)) for u, y in pieces)

    tau = golden_section_tau(sse, TAU_BOUNDS_S, 50)
    rmse, r2 = fit_quality(sse(tau), np.concatenate([y for _, y in pieces]))
    return tau, rmse, r2


def _segments(modes: list[tuple[float, str, bool]], times: np.ndarray,
              airborne=lambda t: np.ones(len(t), dtype=bool)) -> list[Segment]:
    """Spans in an automatic fixed-wing mode, cut at telemetry gaps and where ``airborne(times)`` is false."""
    if not modes or len(times) == 0:
        return []
    spans, cur = [], None
    for t, mode, automatic in modes + [(math.inf, "", False)]:
        if cur is not None and mode != cur[1]:
            spans.append((cur[0], t, cur[1]))
            cur = None
        if cur is None and automatic:
            cur = (t, mode)
    out = []
    for a, b, mode in spans:
        b = min(b, float(times[-1]))
        inside = times[(times >= a) & (times <= b)]
        inside = inside[np.asarray(airborne(inside), dtype=bool)] if len(inside) else inside
        if len(inside) < 2:
            continue
        cuts = np.where(np.diff(inside) > _MAX_GAP_S)[0]
        edges = [inside[0]] + [x for i in cuts for x in (inside[i], inside[i + 1])] + [inside[-1]]
        for s, e in zip(edges[::2], edges[1::2]):
            if e - s >= _MIN_SEGMENT_S:
                out.append(Segment(float(s), float(e), mode))
    return out


def _fit(segments, command: list[tuple[float, float]], response: list[tuple[float, float]], source: str) -> LogFit:
    """Fit one time constant to the (time_s, value) ``command`` and ``response`` over ``segments``, on a 10 Hz grid.

    Segments with fewer than 20 commanded samples, or in which nothing changes, are left out.
    """
    if not segments or len(command) < 2 or len(response) < 2:
        return LogFit(None, None, None, tuple(segments), 0, source)
    ct = np.array([c[0] for c in command])
    cv = np.array([c[1] for c in command])
    rt = np.array([r[0] for r in response])
    rv = np.array([r[1] for r in response])
    pieces, used = [], []
    for seg in segments:
        grid = np.arange(seg.start_s, seg.end_s, _GRID_S)
        idx = np.searchsorted(ct, grid, side="right") - 1
        ok = idx >= 0
        if ok.sum() < 20:
            continue
        grid, idx = grid[ok], idx[ok]
        u = cv[idx]
        y = np.interp(grid, rt, rv)
        if np.ptp(u) == 0 and np.ptp(y) < 1e-6:
            continue  # nothing happens: no information about the time constant
        pieces.append((u, y))
        used.append(seg)
    if not pieces:
        return LogFit(None, None, None, tuple(segments), 0, source)
    tau, rmse, r2 = _joint_fit(pieces, _GRID_S)
    refused = None
    low, high = TAU_BOUNDS_S
    if tau <= low * 1.01 or tau >= high * 0.99:
        refused = f"tau = {tau:.2f} s is at a bound of the search [{low:g}, {high:g}] s: the log does not determine it"
    elif r2 < MIN_R2:
        refused = f"R^2 = {r2:.3f} is below {MIN_R2:g}: a first-order loop does not explain this response"
    return LogFit(tau, rmse, r2, tuple(used), sum(len(y) for _, y in pieces), source, refused)


def identify_log(path, system_id: int | None = None) -> LogIdentification:
    """Fit the roll and airspeed time constants of ``system_id`` (default: the first vehicle) in the log ``path``.

    Raises LogError for a file no reader can use and ValueError for a log without a fixed-wing
    flight (a rotorcraft). A vehicle never airborne is returned with ``refused`` set and no fit.
    """
    flight, log = read_flight(path, system_id)
    why = not_a_fixed_wing(flight)
    if why is not None:
        raise ValueError(f"{path}: {why}")
    roll_cmd, roll_src = flight.roll_command, flight.roll_command_source
    speed_cmd, speed_src = flight.airspeed_command, flight.airspeed_command_source
    grounded = never_airborne(flight)
    if grounded is not None:
        return LogIdentification(flight.system_id, LogFit(None, None, None, (), 0, roll_src),
                                 LogFit(None, None, None, (), 0, speed_src), log.line(), grounded)
    segments = _segments(flight.modes, np.array([t for t, *_ in flight.attitude]), flight.airborne_mask)
    roll = [(t, r) for t, r, _, _ in flight.attitude]
    return LogIdentification(flight.system_id, _fit(segments, roll_cmd, roll, roll_src),
                             _fit(segments, speed_cmd, flight.airspeed, speed_src), log.line())
