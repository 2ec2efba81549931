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

from controller.priority import priority_key
from formation.logs.log_series import has_gps_fix, is_airspeed_command
from formation.results.metrics import compute_metrics
from formation.results.record import RunRecord, priority_ranks
from formation.results.truth import TruthSummary
from formation.scenario import Scenario, ScenarioError, load_scenario, scenario_path
from mavlink.attitude import quaternion_to_euler
from mavlink.dialect import AUTOPILOT_COMPONENT
from mavlink.tlog import TlogError, TlogStats, read_tlog
from mission.geodetic import GeodeticOrigin, ned_from_geodetic
from sim.truth import TruthMonitor

__all__ = ["VehicleLog", "collect_logs", "report", "REPORT_TYPES"]

REPORT_TYPES = {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "NAV_CONTROLLER_OUTPUT",
                "SET_ATTITUDE_TARGET", "COMMAND_INT", "COMMAND_LONG", "HOME_POSITION", "COMMAND_ACK"}
"""The message types a report reads (the others are not decoded)."""
_FINE_HZ = 100.0


@dataclass
class VehicleLog:
    """One vehicle's messages from the tlogs, each list of (time_boot_ms, value) in file order."""

    system_id: int
    gpi: list = field(default_factory=list)
    """(time_boot_ms, GLOBAL_POSITION_INT) of its autopilot."""
    attitude: list = field(default_factory=list)
    """(time_boot_ms, ATTITUDE) of its autopilot."""
    vfr: list = field(default_factory=list)
    """(time_boot_ms of the last GLOBAL_POSITION_INT before it, VFR_HUD): VFR_HUD has no time field."""
    nav: list = field(default_factory=list)
    """(time_boot_ms of the last GLOBAL_POSITION_INT before it, NAV_CONTROLLER_OUTPUT)."""
    roll_cmd: list = field(default_factory=list)
    """(time_boot_ms of the answered state, roll in rad) of the SET_ATTITUDE_TARGET sent to it."""
    speed_cmd: list = field(default_factory=list)
    """(time_boot_ms of the last state seen, airspeed in m/s) of the speed commands sent to it."""
    home: object = None
    """Its last HOME_POSITION, if any."""
    no_fix: int = 0
    """GLOBAL_POSITION_INT with lat = lon = 0 (sent before a GPS fix), left out."""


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
            if comp == AUTOPILOT_COMPONENT and kind in ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD",
                                                        "NAV_CONTROLLER_OUTPUT", "HOME_POSITION"):
                log = logs.setdefault(sysid, VehicleLog(sysid))
                if kind == "GLOBAL_POSITION_INT":
                    if not has_gps_fix(m):  # no position (these lay 3.9e6 m away)
                        log.no_fix += 1
                        continue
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
            elif comp != AUTOPILOT_COMPONENT and kind == "SET_ATTITUDE_TARGET":
                log = logs.setdefault(m.target_system, VehicleLog(m.target_system))
                log.roll_cmd.append((m.time_boot_ms, quaternion_to_euler(m.q)[0]))
            elif comp != AUTOPILOT_COMPONENT and kind in ("COMMAND_INT", "COMMAND_LONG") and is_airspeed_command(m):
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
    """``n`` points of the cubic Hermite path from (p0, v0) to (p1, v1) over ``dt`` seconds, ends included."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * p0 + h10 * dt * v0 + h01 * p1 + h11 * dt * v1


def _vehicle_ids(logs: dict[int, VehicleLog], scenario: Scenario | None) -> list[int]:
    """The system ids of the vehicles in the logs; TlogError for none, ScenarioError if the scenario has another count."""
    if not logs:
        raise TlogError("no vehicle in the logs: no system sent GLOBAL_POSITION_INT from its autopilot")
    ids = list(logs)
    if scenario is not None and len(ids) != scenario.vehicles:
        raise ScenarioError(f"the logs hold {len(ids)} vehicles (system ids {ids}) but {scenario.name} has "
                            f"{scenario.vehicles}")
    return ids


def _control_times(logs: dict[int, VehicleLog], scenario: Scenario | None, ts: float) -> tuple[np.ndarray, float]:
    """The control steps every vehicle's positions cover, as time_boot_ms, and the first time all are in the logs.

    With a scenario the steps are those of the scenario's clock (k * Ts from 0, at most its
    steps); without, they start at that first common time. TlogError if not one step is covered.
    """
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
    return start_ms + np.arange(k0, k1 + 1) * step_ms, first


def _origin_of_logs(logs: dict[int, VehicleLog], ids: list[int]) -> GeodeticOrigin:
    """The NED origin of logs flown without a scenario: a HOME_POSITION if any, else the first vehicle's first fix."""
    home = next((log.home for log in logs.values() if log.home is not None), None)
    g0 = logs[ids[0]].gpi[0][1]
    return (GeodeticOrigin(home.latitude * 1e-7, home.longitude * 1e-7, home.altitude * 1e-3) if home
            else GeodeticOrigin(g0.lat * 1e-7, g0.lon * 1e-7, g0.alt * 1e-3 - g0.relative_alt * 1e-3))


def _vehicle_states(log: VehicleLog, ms: np.ndarray, origin: GeodeticOrigin) -> tuple[np.ndarray, np.ndarray]:
    """One vehicle's states (north_m, east_m, psi_rad, v_m_s, roll_rad) and NE velocities (m/s) at ``ms``.

    Without ATTITUDE the heading is the course of the velocity and the roll is 0.
    """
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
        yaw, roll = np.unwrap(np.arctan2(ve, vn)), np.zeros(len(ms))
    return np.column_stack([north, east, yaw, np.hypot(vn, ve), roll]), np.column_stack([vn, ve])


def _vehicle_commands(log: VehicleLog, ms: np.ndarray) -> np.ndarray:
    """One vehicle's (airspeed m/s, roll rad) commands in force at ``ms``: NaN where the logs hold none.

    What it was sent (SET_ATTITUDE_TARGET, speed commands) if anything, else what its own
    navigation asked its loops for (NAV_CONTROLLER_OUTPUT).
    """
    command = np.full((len(ms), 2), np.nan)
    if log.roll_cmd:
        command[:, 1] = _held(log.roll_cmd, ms)
        command[:, 0] = _held(log.speed_cmd, ms) if log.speed_cmd else np.nan
    elif log.nav:  # ArduPilot's own navigation: what its attitude and speed loops were asked for
        command[:, 1] = np.radians(_held([(t, m.nav_roll) for t, m in log.nav], ms))
        vfr = _held([(t, m.airspeed) for t, m in log.vfr], ms) if log.vfr else np.nan
        # ArduPlane fills aspd_error in cm/s (GCS_Mavlink.cpp: airspeed_error * 100), not the m/s of the spec
        command[:, 0] = vfr + 0.01 * _held([(t, m.aspd_error) for t, m in log.nav], ms)
    return command


def _flown(logs: dict[int, VehicleLog], ids: list[int], ms: np.ndarray,
           origin: GeodeticOrigin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States (K, V, 5), NE velocities (K, V, 2) and commands (K, V, 2, NaN where unknown) of every vehicle at ``ms``."""
    steps, nv = len(ms), len(ids)
    state = np.zeros((steps, nv, 5))
    velocity = np.zeros((steps, nv, 2))
    command = np.full((steps, nv, 2), np.nan)
    for v, sysid in enumerate(ids):
        state[:, v], velocity[:, v] = _vehicle_states(logs[sysid], ms, origin)
        command[:, v] = _vehicle_commands(logs[sysid], ms)
    return state, velocity, command


def _desired_slots(scenario: Scenario | None, time_s: np.ndarray, vehicles: int) -> np.ndarray:
    """(K, V, 2) north and east of every vehicle's slot in the scenario at ``time_s``; NaN without a scenario."""
    if scenario is not None:
        return np.stack([scenario.mission(v).slot_track(time_s)[:, :2] for v in range(vehicles)], axis=1)
    return np.full((len(time_s), vehicles, 2), np.nan)


def _priorities(err: np.ndarray) -> np.ndarray:
    """(K, V) ranks by distance error at each step, as the agents rank (centimetres, smaller first; NaN as 0)."""
    steps, nv = err.shape
    priority = np.zeros((steps, nv), dtype=int)
    for k in range(steps):
        priority[k] = priority_ranks([(priority_key(v, float(err[k, v]), False).error_cm if np.isfinite(err[k, v]) else 0, v)
                                      for v in range(nv)])
    return priority


def _commands_in_force(command: np.ndarray, state: np.ndarray) -> np.ndarray:
    """``command`` with its gaps filled: before the first command, the state's speed and roll are in force."""
    held_command = command.copy()
    for v in range(command.shape[1]):
        for c, col in ((0, 3), (1, 4)):
            missing = ~np.isfinite(held_command[:, v, c])
            held_command[missing, v, c] = state[missing, v, col]
    return held_command


def _replay_record(ts: float, time_s: np.ndarray, state: np.ndarray, command: np.ndarray,
                   desired: np.ndarray) -> RunRecord:
    """The RunRecord of a replay: no solves (NaN, all ok), no avoidance; a vehicle without a slot is its own slot."""
    steps, nv = state.shape[:2]
    err = np.linalg.norm(state[:, :, :2] - desired, axis=2)
    held_command = _commands_in_force(command, state)
    return RunRecord(
        sample_time_s=ts, vehicle_ids=tuple(range(nv)), time_s=time_s, state=state, command=held_command,
        initial_command=held_command[0].copy(), desired_ne=np.where(np.isfinite(desired), desired, state[:, :, :2]),
        priority=_priorities(err), solve_time_ms=np.full((steps, nv), np.nan), solver_ok=np.ones((steps, nv), dtype=bool),
        obstacle_avoidance=np.zeros((steps, nv), dtype=bool), collision_avoidance=np.zeros((steps, nv), dtype=bool),
        slots_known=bool(np.isfinite(desired).all()),
    )


def _truth_between_samples(state: np.ndarray, velocity: np.ndarray, scenario: Scenario | None,
                           ts: float) -> TruthSummary:
    """Separations and incursions on the Hermite paths between the steps' samples, at ``_FINE_HZ``.

    Without a scenario: no obstacles, and 2 x 20 m as the collision distance.
    """
    steps, nv = state.shape[:2]
    obstacles = scenario.obstacles if scenario else ()
    d_m = scenario.nmpc.safety.collision_radius_m if scenario else 20.0
    truth = TruthMonitor(nv, obstacles, 2 * d_m)
    n_fine = int(round(ts * _FINE_HZ)) + 1
    for k in range(steps - 1):
        paths = np.stack([_hermite(state[k, v, :2], velocity[k, v], state[k + 1, v, :2], velocity[k + 1, v], ts, n_fine)
                          for v in range(nv)], axis=1)
        truth.observe_step(paths)
    return TruthSummary.from_monitor(truth)


def _replay_metrics(record: RunRecord, summary: TruthSummary, scenario: Scenario | None) -> dict:
    """metrics.json of a replay; without a scenario, everything measured against slots or limits is None."""
    if scenario is not None:
        return compute_metrics(record, summary, scenario=scenario.name, plant=scenario.plant_spec, transport="replay",
                               seed=scenario.seed, limits=scenario.nmpc.limits, solver_name="none", wall_time_s=0.0)
    from controller.settings import CommandLimits

    metrics = compute_metrics(record, summary, scenario="tlog", plant="unknown", transport="replay", seed=0,
                              limits=CommandLimits(), solver_name="none", wall_time_s=0.0)
    for key in ("rendezvous_time_s", "formation_error_rms_m", "formation_error_max_m",
                "formation_error_max_settled_m", "command_violations"):
        metrics[key] = None
    for pv in metrics["per_vehicle"]:
        pv.update(rendezvous_time_s=None, error_rms_m=None, error_max_m=None)
    return metrics


def _add_log_facts(metrics: dict, ids: list[int], stats: list[TlogStats]) -> None:
    """Null what no tlog holds (solves, avoidance, deadlines); add the system ids and what each tlog gave."""
    metrics["solver"] = {"name": None, "solves": None, "failures": None, "median_ms": None, "p99_ms": None,
                         "max_ms": None}
    metrics["obstacle_avoidance_steps"] = None
    metrics["collision_avoidance_steps"] = None
    metrics["missed_deadlines"] = None
    metrics["system_ids"] = ids
    metrics["tlogs"] = [{"path": s.path, "decoded": s.decoded, "unknown_ids": s.unknown_ids, "bad_crc": s.bad_crc,
                         "skipped_bytes": s.skipped_bytes, "truncated_tail_bytes": s.truncated_tail_bytes}
                        for s in stats]


def report(inputs: list[Path], scenario: Scenario | None, out_dir: Path, stream: TextIO | None = None,
           sample_time_s: float | None = None) -> dict:
    """Rebuild the run directory of RESULTS.md in ``out_dir`` from the tlogs ``inputs``; return its metrics.

    The control step is ``sample_time_s``, else the scenario's, else 0.5 s. Without a scenario,
    time starts when every vehicle is in the logs. Each tlog's summary line goes to ``stream``
    if given. Raises TlogError for logs without a vehicle or a whole control step, and
    ScenarioError when the logs and the scenario have different numbers of vehicles.
    """
    from formation.results.run_dir import write_run_dir

    logs, stats = collect_logs(inputs)
    if stream is not None:
        for s in stats:
            print(f"  {s.summary()}", file=stream)
        for log in logs.values():
            if log.no_fix:
                print(f"  system {log.system_id}: {log.no_fix} GLOBAL_POSITION_INT before a GPS fix (lat = lon = 0) "
                      "left out", file=stream)
    ids = _vehicle_ids(logs, scenario)
    ts = sample_time_s or (scenario.nmpc.sample_time_s if scenario else 0.5)
    ms, first = _control_times(logs, scenario, ts)
    origin = scenario.origin if scenario is not None else _origin_of_logs(logs, ids)
    state, velocity, command = _flown(logs, ids, ms, origin)
    time_s = ms / 1000.0 - (0.0 if scenario is not None else first / 1000.0)
    record = _replay_record(ts, time_s, state, command, _desired_slots(scenario, time_s, len(ids)))
    metrics = _replay_metrics(record, _truth_between_samples(state, velocity, scenario, ts), scenario)
    _add_log_facts(metrics, ids, stats)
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
    """The scenario a run's metrics.json names, with its seed and plant; None if there is none or it cannot be found."""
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
