"""``formation identify``: the NMPC's first-order inner-loop model fitted to a flight log.

Roll: commanded roll (SET_ATTITUDE_TARGET sent to the vehicle, or ArduPilot's
NAV_CONTROLLER_OUTPUT.nav_roll) against ATTITUDE.roll. Airspeed: commanded airspeed
(MAV_CMD_GUIDED_CHANGE_SPEED / DO_CHANGE_SPEED, or VFR_HUD.airspeed + aspd_error) against
VFR_HUD.airspeed. Only the segments flown in GUIDED or in ArduPlane's fixed-wing automatic
modes (AUTO, RTL, LOITER, CIRCLE, TAKEOFF) are used, each at least 5 s long and without a
gap of telemetry over 1 s; QuadPlane (VTOL) modes and manual flight are not. One time
constant is fitted to all segments together (each simulated from its own first sample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation.identify.first_order_fit import simulate_first_order
from formation.logs.log_series import read_flight
from mavlink.modes import FIXED_WING_AUTO_MODES

__all__ = ["Segment", "LogFit", "LogIdentification", "identify_log"]

_GRID_S = 0.1
_MIN_SEGMENT_S = 5.0
_MAX_GAP_S = 1.0


@dataclass(frozen=True)
class Segment:
    start_s: float
    end_s: float
    mode: str


@dataclass(frozen=True)
class LogFit:
    tau_s: float | None
    rmse: float | None
    r2: float | None
    segments: tuple[Segment, ...]
    samples: int
    command_source: str


@dataclass(frozen=True)
class LogIdentification:
    system_id: int
    roll: LogFit
    airspeed: LogFit
    skipped: str


def _joint_fit(pieces: list[tuple[np.ndarray, np.ndarray]], dt: float) -> tuple[float, float, float]:
    def sse(tau: float) -> float:
        return sum(float(np.sum((simulate_first_order(u, y[0], dt, tau) - y) ** 2)) for u, y in pieces)

    lo, hi = math.log(0.05), math.log(30.0)
    g = (math.sqrt(5) - 1) / 2
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = sse(math.exp(c)), sse(math.exp(d))
    for _ in range(50):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = sse(math.exp(c))
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = sse(math.exp(d))
    tau = math.exp((lo + hi) / 2)
    total = sse(tau)
    y_all = np.concatenate([y for _, y in pieces])
    sst = float(np.sum((y_all - y_all.mean()) ** 2))
    return tau, math.sqrt(total / len(y_all)), (1 - total / sst) if sst > 0 else float("nan")


def _segments(modes: list[tuple[float, int]], times: np.ndarray) -> list[Segment]:
    """Spans in an automatic fixed-wing mode, cut at telemetry gaps."""
    if not modes or len(times) == 0:
        return []
    spans, cur = [], None
    for t, mode in modes + [(math.inf, -1)]:
        if cur is not None and mode != cur[1]:
            spans.append((cur[0], t, cur[1]))
            cur = None
        if cur is None and mode in FIXED_WING_AUTO_MODES:
            cur = (t, mode)
    out = []
    for a, b, mode in spans:
        b = min(b, float(times[-1]))
        inside = times[(times >= a) & (times <= b)]
        if len(inside) < 2:
            continue
        cuts = np.where(np.diff(inside) > _MAX_GAP_S)[0]
        edges = [inside[0]] + [x for i in cuts for x in (inside[i], inside[i + 1])] + [inside[-1]]
        for s, e in zip(edges[::2], edges[1::2]):
            if e - s >= _MIN_SEGMENT_S:
                out.append(Segment(float(s), float(e), FIXED_WING_AUTO_MODES[mode]))
    return out


def _fit(segments, command: list[tuple[float, float]], response: list[tuple[float, float]], source: str) -> LogFit:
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
    return LogFit(tau, rmse, r2, tuple(used), sum(len(y) for _, y in pieces), source)


def identify_log(path, system_id: int | None = None) -> LogIdentification:
    flight = read_flight(path, system_id)
    segments = _segments(flight.modes, np.array([t for t, _ in flight.roll]))
    roll_cmd, roll_src = flight.roll_command()
    speed_cmd, speed_src = flight.airspeed_command()
    return LogIdentification(flight.system_id, _fit(segments, roll_cmd, flight.roll, roll_src),
                             _fit(segments, speed_cmd, flight.airspeed, speed_src), flight.summary)
