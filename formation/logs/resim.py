"""``formation resim``: a log's commands replayed open loop into a simulated aircraft.

The commanded roll and airspeed of the log, of any format (as ``formation identify`` reads them), drive the
chosen plant from the logged state at the start of the first usable segment. The simulated
roll, airspeed and path are compared with the logged ones over time, and plotted. A plant that
matches the aircraft shows small errors in roll and airspeed; the path error grows anyway, as
an open-loop replay drifts.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from formation.logs.log_series import never_airborne, not_a_fixed_wing, read_flight
from formation.logs.vehicle_series import AIRBORNE_SPEED_M_S
from formation.results.plots import pyplot, save_figure
from mission.geodetic import GeodeticOrigin, ned_from_geodetic

__all__ = ["ResimResult", "resim"]

_STEP_S = 0.1


@dataclass(frozen=True)
class ResimResult:
    """The logged and the simulated flight on one time grid (10 Hz, from the replay's start)."""

    time_s: np.ndarray
    """(K,) seconds since the start of the replay."""
    logged: np.ndarray
    """(K, 5) north_m, east_m, psi_rad, v_m_s, roll_rad of the log."""
    simulated: np.ndarray
    """(K, 5) the same of the plant (heading unwrapped next to the logged one)."""
    command: np.ndarray
    """(K, 2) airspeed (m/s) and roll (rad) commanded."""
    plant: str
    """The plant's spec (kinematic, jsbsim:AIRCRAFT)."""

    def errors(self) -> dict:
        """RMS roll (deg) and airspeed (m/s) errors, final and largest position errors (m), simulated - logged."""
        d = self.simulated - self.logged
        return {"roll_rms_deg": float(np.degrees(np.sqrt(np.mean(d[:, 4] ** 2)))),
                "airspeed_rms_m_s": float(np.sqrt(np.mean(d[:, 3] ** 2))),
                "position_final_m": float(np.hypot(*d[-1, :2])),
                "position_max_m": float(np.hypot(d[:, 0], d[:, 1]).max())}


def _held(samples, times):
    """The last sample value at or before each of ``times`` (the first one before it)."""
    t = np.array([s[0] for s in samples])
    v = np.array([s[1] for s in samples])
    idx = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 1)
    return v[idx]


def resim(path: Path, make_aircraft, plant_name: str, system_id: int | None = None,
          origin: GeodeticOrigin | None = None) -> ResimResult:
    """Replay the log's commands into ``make_aircraft(initial_state, altitude_m)``; compare with the log.

    The replay starts when there are commands and, if the log has them, in an automatic
    fixed-wing mode; it ends at the last position or at the first switch out of those modes.
    The NED origin is ``origin``, else the log's home, else its first position. Raises
    ValueError for a log without positions, attitudes, commands or 1 s to replay.
    """
    flight, _ = read_flight(path, system_id)
    why = not_a_fixed_wing(flight)
    if why is not None:
        raise ValueError(f"{path}: {why}: nothing to replay into a fixed-wing plant")
    why = never_airborne(flight)
    if why is not None:
        raise ValueError(f"{path}: {why}: nothing to replay")
    position, attitude = flight.position, flight.attitude
    if not position or not attitude:
        raise ValueError(f"{path}: no positions and attitudes of system {flight.system_id}: nothing to replay")
    roll_cmd = flight.roll_command
    speed_cmd = flight.airspeed_command or flight.airspeed  # no airspeed command at all: hold the flown one
    if not roll_cmd or not speed_cmd:
        raise ValueError(f"{path}: no roll and airspeed commands of system {flight.system_id} to replay")
    modes = flight.modes
    auto = [t for t, _, automatic in modes if automatic]
    start = max(auto[0] if auto else position[0][0], roll_cmd[0][0], speed_cmd[0][0], attitude[0][0])
    end = position[-1][0]
    if auto:  # until the first switch out of the automatic fixed-wing modes
        later = [t for t, _, automatic in modes if t > start and not automatic]
        end = min(end, later[0]) if later else end
    times = np.arange(start, end, _STEP_S)
    if len(times) < 10:
        raise ValueError(f"{path}: less than 1 s of flight with commands to replay")
    airborne = flight.airborne_test()
    if not any(airborne(float(t)) for t in times[:: max(1, len(times) // 200)]):
        raise ValueError(f"{path}: system {flight.system_id} never flies in the stretch to replay (disarmed, landed, or "
                         f"below {AIRBORNE_SPEED_M_S:g} m/s): no airborne segment")
    p = np.array(position)
    origin = origin or (GeodeticOrigin(*flight.home) if flight.home else GeodeticOrigin(p[0, 1], p[0, 2], p[0, 3]))
    north, east, _ = ned_from_geodetic(origin, np.interp(times, p[:, 0], p[:, 1]), np.interp(times, p[:, 0], p[:, 2]),
                                       0.0)
    vel = np.array(flight.velocity) if flight.velocity else np.zeros((1, 3))
    vn, ve = np.interp(times, vel[:, 0], vel[:, 1]), np.interp(times, vel[:, 0], vel[:, 2])
    a = np.array(attitude)
    psi = np.interp(times, a[:, 0], np.unwrap(a[:, 3]))
    roll = np.interp(times, a[:, 0], a[:, 1])
    flown = np.array(flight.airspeed) if flight.airspeed else None
    speed = np.interp(times, flown[:, 0], flown[:, 1]) if flown is not None else np.hypot(vn, ve)
    logged = np.column_stack([north, east, psi, speed, roll])
    command = np.column_stack([_held(speed_cmd, times), _held(roll_cmd, times)])
    altitude = float(np.interp(start, p[:, 0], p[:, 3]))
    aircraft = make_aircraft(logged[0].copy(), altitude)
    sim = np.empty_like(logged)
    sim[0] = aircraft.state
    for k in range(1, len(times)):
        aircraft.advance(command[k - 1], _STEP_S)
        sim[k] = aircraft.state
    sim[:, 2] = logged[0, 2] + np.unwrap(sim[:, 2] - logged[0, 2])
    return ResimResult(times - times[0], logged, sim, command, plant_name)


def write_resim(out_dir: Path, result: ResimResult, title: str) -> Path:
    """Write resim.png (roll, airspeed, their errors and the position error against time) and resim.json.

    resim.json holds ``errors()``, the plant and the duration (s). Returns the PNG's path.
    """
    plt = pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    t = result.time_s
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    axes[0].plot(t, np.degrees(result.command[:, 1]), "k--", lw=0.8, label="commanded")
    axes[0].plot(t, np.degrees(result.logged[:, 4]), lw=1.2, label="logged")
    axes[0].plot(t, np.degrees(result.simulated[:, 4]), lw=1.0, label=f"simulated ({result.plant})")
    axes[0].set_ylabel("roll (deg)")
    axes[1].plot(t, result.command[:, 0], "k--", lw=0.8, label="commanded")
    axes[1].plot(t, result.logged[:, 3], lw=1.2, label="logged")
    axes[1].plot(t, result.simulated[:, 3], lw=1.0, label="simulated")
    axes[1].set_ylabel("airspeed (m/s)")
    axes[2].plot(t, np.degrees(result.simulated[:, 4] - result.logged[:, 4]), lw=1.0, label="roll error (deg)")
    axes[2].plot(t, result.simulated[:, 3] - result.logged[:, 3], lw=1.0, label="airspeed error (m/s)")
    axes[2].set_ylabel("simulated - logged")
    axes[3].plot(t, np.hypot(*(result.simulated[:, :2] - result.logged[:, :2]).T), lw=1.0, label="position (open loop)")
    axes[3].set_ylabel("position error (m)")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_title(title)
    fig.tight_layout()
    path = out_dir / "resim.png"
    save_figure(fig, path)
    (out_dir / "resim.json").write_text(json.dumps(result.errors() | {"plant": result.plant,
                                                                      "duration_s": float(t[-1])}, indent=2) + "\n")
    return path
