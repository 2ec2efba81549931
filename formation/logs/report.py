"""``formation report``: a run directory rebuilt from tlogs alone.

Works on the project's own runs (one tlog per vehicle, in ``RUN_DIR/tlogs/``) and on other
logs (ArduPlane's among them), doing what the logs allow:

- **states** at every control step from GLOBAL_POSITION_INT (position in the scenario's frame,
  velocity) and ATTITUDE (heading, roll) of each vehicle's autopilot (component 1). Samples
  that fall between control steps are interpolated;
- **commands**: the roll of SET_ATTITUDE_TARGET and the airspeed of
  MAV_CMD_GUIDED_CHANGE_SPEED / MAV_CMD_DO_CHANGE_SPEED that the vehicle received. ArduPilot's
  own navigation shows as NAV_CONTROLLER_OUTPUT: nav_roll, and airspeed + aspd_error (which
  ArduPlane sends in cm/s);
- **desired slots and distance errors**, when a scenario is given (``--scenario``, or the one
  named in RUN_DIR/metrics.json);
- **separations and incursions** on paths rebuilt between samples by cubic Hermite
  interpolation of position and velocity, at 100 Hz.

What no tlog holds is reported as null: solve times and the avoidance steps (they live
inside the agents).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from formation.logs.log_series import SPEED_COMMANDS
from formation.results.metrics import compute_metrics
from formation.results.record import RunRecord
from formation.results.truth import TruthSummary
from formation.scenario.loader import Scenario, ScenarioError, load_scenario, scenario_path
from mavlink.attitude import quaternion_to_euler
from mavlink.dialect import mavlink
from mavlink.tlog import TlogError, TlogStats, read_tlog
from mission.geodetic import GeodeticOrigin, ned_from_geodetic
from sim.truth import TruthMonitor

__all__ = ["VehicleLog", "collect_logs", "report", "REPORT_TYPES"]

REPORT_TYPES = {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "NAV_CONTROLLER_OUTPUT",
                "SET_ATTITUDE_TARGET", "COMMAND_INT", "COMMAND_LONG", "HOME_POSITION", "COMMAND_ACK"}
_AUTOPILOT = mavlink.MAV_COMP_ID_AUTOPILOT1
_FINE_HZ = 100.0


@dataclass
class VehicleLog:
    system_id: int
    gpi: list = field(default_factory=list)        # (time_boot_ms, msg)
    attitude: list = field(default_factory=list)
    vfr: list = field(default_factory=list)         # (order, msg) - VFR_HUD has no time field
    nav: list = field(default_factory=list)
    roll_cmd: list = field(default_factory=list)    # (time_boot_ms of the answered state, roll)
    speed_cmd: list = field(default_factory=list)   # (time_boot_ms of the last state seen, m/s)
    home: object = None


def collect_logs(paths: list[Path]) -> tuple[dict[int, VehicleLog], list[TlogStats]]:
    """Per-vehicle messages from any number of tlogs (a vehicle = a system with an autopilot sending positions)."""
    logs: dict[int, VehicleLog] = {}
    all_stats = []
    for path in paths:
        records, stats = read_tlog(path, REPORT_TYPES)
        all_stats.append(stats)
        last_ms: dict[int, int] = {}
        for rec in records:
            m = rec.message
            kind, sysid, comp = m.get_type(), m.get_srcSystem(), m.get_srcComponent()
            if comp == _AUTOPILOT and kind in ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "NAV_CONTROLLER_OUTPUT",
                                               "HOME_POSITION"):
                log = logs.setdefault(sysid, VehicleLog(sysid))
                if kind == "GLOBAL_POSITION_INT":
                    log.gpi.append((m.time_boot_ms, m))
                    last_ms[sysid] = m.time_boot_ms
                elif kind == "ATTITUDE":
                    log.attitude.append((m.time_boot_ms, m))
                elif kind == "VFR_HUD":
                    log.vfr.append((last_ms.get(sysid, 0), m))
                elif kind == "NAV_CONTROLLER_OUTPUT":
                    log.nav.append((last_ms.get(sysid, 0), m))
                else:
                    log.home = m
            elif comp != _AUTOPILOT and kind == "SET_ATTITUDE_TARGET":
                log = logs.setdefault(m.target_system, VehicleLog(m.target_system))
                log.roll_cmd.append((m.time_boot_ms, quaternion_to_euler(m.q)[0]))
            elif comp != _AUTOPILOT and kind in ("COMMAND_INT", "COMMAND_LONG") and m.command in SPEED_COMMANDS:
                if m.param1 == mavlink.SPEED_TYPE_AIRSPEED and math.isfinite(m.param2) and m.param2 > 0:
                    log = logs.setdefault(m.target_system, VehicleLog(m.target_system))
                    log.speed_cmd.append((last_ms.get(m.target_system, 0), float(m.param2)))
    vehicles = {s: log for s, log in logs.items() if log.gpi}
    return dict(sorted(vehicles.items())), all_stats


def _series(samples: list, ms: np.ndarray, getter) -> np.ndarray:
    """Values of ``getter(msg)`` at ``ms``: exact where a sample is there, else linear between samples."""
    t = np.array([s[0] for s in samples], dtype=float)
    v = np.array([getter(s[1]) for s in samples], dtype=float)
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    return np.interp(ms, t, v)


def _held(samples: list, ms: np.ndarray) -> np.ndarray:
    """The last value sent at or before each of ``ms`` (NaN before the first)."""
    out = np.full(len(ms), np.nan)
    if not samples:
        return out
    t = np.array([s[0] for s in samples], dtype=float)
    v = np.array([s[1] for s in samples], dtype=float)
    idx = np.searchsorted(t, ms, side="right") - 1
    ok = idx >= 0
    out[ok] = v[idx[ok]]
    return out


def _hermite(p0, v0, p1, v1, dt, n):
    s = np.linspace(0.0, 1.0, n)[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * p0 + h10 * dt * v0 + h01 * p1 + h11 * dt * v1


def report(inputs: list[Path], scenario: Scenario | None, out_dir: Path, stream: TextIO | None = None,
           sample_time_s: float | None = None) -> dict:
    """Rebuild the run directory of RESULTS.md in ``out_dir`` from the tlogs ``inputs``."""
    from formation.results.run_dir import write_run_dir

    logs, stats = collect_logs(inputs)
    if stream is not None:
        for s in stats:
            print(f"  {s.summary()}", file=stream)
    if not logs:
        raise TlogError("no vehicle in the logs: no system sent GLOBAL_POSITION_INT from its autopilot")
    ids = list(logs)
    if scenario is not None and len(ids) != scenario.vehicles:
        raise ScenarioError(f"the logs hold {len(ids)} vehicles (system ids {ids}) but {scenario.name} has "
                            f"{scenario.vehicles}")
    ts = sample_time_s or (scenario.nmpc.sample_time_s if scenario else 0.5)
    first = max(log.gpi[0][0] for log in logs.values())  # every vehicle is in the logs from here
    last = min(log.gpi[-1][0] for log in logs.values())
    step_ms = ts * 1000.0
    start_ms = 0.0 if scenario is not None else first
    k0 = int(math.ceil((first - start_ms) / step_ms - 1e-9))
    k1 = int(math.floor((last - start_ms) / step_ms + 1e-9))
    if scenario is not None:
        k1 = min(k1, scenario.steps - 1)
    if k1 < k0:
        raise TlogError("the logs cover less than one control step")
    ms = start_ms + np.arange(k0, k1 + 1) * step_ms
    steps, nv = len(ms), len(ids)
    if scenario is not None:
        origin = scenario.origin
    else:
        home = next((log.home for log in logs.values() if log.home is not None), None)
        g0 = logs[ids[0]].gpi[0][1]
        origin = (GeodeticOrigin(home.latitude * 1e-7, home.longitude * 1e-7, home.altitude * 1e-3) if home
                  else GeodeticOrigin(g0.lat * 1e-7, g0.lon * 1e-7, g0.alt * 1e-3 - g0.relative_alt * 1e-3))
    state = np.zeros((steps, nv, 5))
    velocity = np.zeros((steps, nv, 2))
    command = np.full((steps, nv, 2), np.nan)
    for v, sysid in enumerate(ids):
        log = logs[sysid]
        lat = _series(log.gpi, ms, lambda m: m.lat * 1e-7)
        lon = _series(log.gpi, ms, lambda m: m.lon * 1e-7)
        north, east, _ = ned_from_geodetic(origin, lat, lon, 0.0)
        vn = _series(log.gpi, ms, lambda m: m.vx * 0.01)
        ve = _series(log.gpi, ms, lambda m: m.vy * 0.01)
        if log.attitude:  # unwrap the samples first: interpolating across +-pi would swing through 0
            yaw_samples = np.unwrap([m.yaw for _, m in sorted(log.attitude, key=lambda s: s[0])])
            att_times = sorted(t for t, _ in log.attitude)
            yaw = np.interp(ms, att_times, yaw_samples)
            roll = _series(log.attitude, ms, lambda m: m.roll)
        else:
            yaw, roll = np.unwrap(np.arctan2(ve, vn)), np.zeros(steps)
        state[:, v] = np.column_stack([north, east, yaw, np.hypot(vn, ve), roll])
        velocity[:, v] = np.column_stack([vn, ve])
        if log.roll_cmd:
            command[:, v, 1] = _held(log.roll_cmd, ms)
            command[:, v, 0] = _held(log.speed_cmd, ms) if log.speed_cmd else np.nan
        elif log.nav:  # ArduPilot's own navigation: what its attitude and speed loops were asked for
            command[:, v, 1] = np.radians(_held([(t, m.nav_roll) for t, m in log.nav], ms))
            vfr = _held([(t, m.airspeed) for t, m in log.vfr], ms) if log.vfr else np.nan
            # ArduPlane fills aspd_error in cm/s (GCS_Mavlink.cpp: airspeed_error * 100), not the m/s of the spec
            command[:, v, 0] = vfr + 0.01 * _held([(t, m.aspd_error) for t, m in log.nav], ms)
    time_s = ms / 1000.0 - (0.0 if scenario is not None else first / 1000.0)
    if scenario is not None:
        desired = np.stack([scenario.mission(v).slot_track(time_s)[:, :2] for v in range(nv)], axis=1)
    else:
        desired = np.full((steps, nv, 2), np.nan)
    err = np.linalg.norm(state[:, :, :2] - desired, axis=2)
    priority = np.zeros((steps, nv), dtype=int)
    for k in range(steps):
        order = sorted(range(nv), key=lambda v: (round(float(err[k, v]) * 100) if np.isfinite(err[k, v]) else 0, v))
        priority[k, order] = np.arange(1, nv + 1)
    held_command = command.copy()
    for v in range(nv):  # before the first command: the state's speed and roll (the command in force)
        for c, col in ((0, 3), (1, 4)):
            missing = ~np.isfinite(held_command[:, v, c])
            held_command[missing, v, c] = state[missing, v, col]
    record = RunRecord(
        sample_time_s=ts, vehicle_ids=tuple(range(nv)), time_s=time_s, state=state, command=held_command,
        initial_command=held_command[0].copy(), desired_ne=np.where(np.isfinite(desired), desired, state[:, :, :2]),
        priority=priority, solve_time_ms=np.full((steps, nv), np.nan), solver_ok=np.ones((steps, nv), dtype=bool),
        obstacle_avoidance=np.zeros((steps, nv), dtype=bool), collision_avoidance=np.zeros((steps, nv), dtype=bool),
    )
    obstacles = scenario.obstacles if scenario else ()
    d_m = scenario.nmpc.safety.collision_radius_m if scenario else 20.0
    truth = TruthMonitor(nv, obstacles, 2 * d_m)
    n_fine = int(round(ts * _FINE_HZ)) + 1
    for k in range(steps - 1):
        paths = np.stack([_hermite(state[k, v, :2], velocity[k, v], state[k + 1, v, :2], velocity[k + 1, v], ts, n_fine)
                          for v in range(nv)], axis=1)
        truth.observe_step(paths)
    summary = TruthSummary.from_monitor(truth)
    if scenario is not None:
        metrics = compute_metrics(record, summary, scenario=scenario.name, plant=scenario.plant_spec, transport="replay",
                                  seed=scenario.seed, limits=scenario.nmpc.limits, solver_name="none", wall_time_s=0.0)
    else:
        from controller.settings import CommandLimits

        metrics = compute_metrics(record, summary, scenario="tlog", plant="unknown", transport="replay", seed=0,
                                  limits=CommandLimits(), solver_name="none", wall_time_s=0.0)
        for key in ("rendezvous_time_s", "formation_error_rms_m", "formation_error_max_m",
                    "formation_error_max_settled_m", "command_violations"):
            metrics[key] = None
        for pv in metrics["per_vehicle"]:
            pv.update(rendezvous_time_s=None, error_rms_m=None, error_max_m=None)
    metrics["solver"] = {"name": None, "solves": None, "failures": None, "median_ms": None, "p99_ms": None,
                         "max_ms": None}
    metrics["obstacle_avoidance_steps"] = None
    metrics["collision_avoidance_steps"] = None
    metrics["missed_deadlines"] = None
    metrics["system_ids"] = ids
    metrics["tlogs"] = [{"path": s.path, "decoded": s.decoded, "unknown_ids": s.unknown_ids, "bad_crc": s.bad_crc,
                         "skipped_bytes": s.skipped_bytes, "truncated_tail_bytes": s.truncated_tail_bytes}
                        for s in stats]
    write_run_dir(out_dir, scenario, record, metrics)
    return metrics


def inputs_of(target: list[str]) -> tuple[list[Path], Path | None]:
    """The tlogs named on the command line, or those of a run directory (and its metrics.json)."""
    if len(target) == 1 and Path(target[0]).is_dir():
        run_dir = Path(target[0])
        tlogs = sorted((run_dir / "tlogs").glob("*.tlog")) or sorted(run_dir.glob("*.tlog"))
        if not tlogs:
            raise TlogError(f"{run_dir}: no tlogs in it (looked in tlogs/ and the directory itself)")
        metrics = run_dir / "metrics.json"
        return tlogs, metrics if metrics.is_file() else None
    return [Path(t) for t in target], None


def scenario_for(metrics_path: Path | None) -> Scenario | None:
    if metrics_path is None:
        return None
    try:
        meta = json.loads(metrics_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    candidate = scenario_path(str(meta.get("scenario")))
    if not candidate.is_file():
        return None
    scenario = load_scenario(candidate)
    return scenario.with_overrides(seed=int(meta.get("seed", scenario.seed)),
                                   plant=meta.get("plant") if meta.get("plant") else None)
