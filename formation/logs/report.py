"""``formation report``: a run directory rebuilt from flight logs alone.

Works on the project's own runs (one tlog per vehicle, in ``RUN_DIR/tlogs/``) and on other
logs (ArduPlane's tlogs and DataFlash logs, PX4's ULogs), read through
``formation.logs.log_reader`` and so the same whatever their format, doing what the logs allow:

- **states** at every control step from each vehicle's positions (with velocities over ground)
  and attitudes (heading, roll). Samples that fall between control steps are interpolated;
- **commands**: the roll and airspeed commands of its ``VehicleSeries`` (what was sent to the
  vehicle, else what its own navigation asked its loops for), held from one to the next;
- **desired slots and distance errors**, when a scenario is given (``--scenario``, or the one
  named in RUN_DIR/metrics.json);
- **separations and incursions** on paths rebuilt between samples by cubic Hermite
  interpolation of position and velocity, at 100 Hz;
- **solve times, solver outcomes and avoidance flags** from the agents' own step logs
  (``agent<i>.csv``, see ``formation.logs.agent_steps``) when they lie beside the logs.

What the logs do not hold is reported as null (the solver and avoidance figures without agent
step logs, the missed deadlines always).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TextIO

import numpy as np

from controller.priority import priority_key
from formation.logs.agent_steps import fill_agent_steps, find_agent_logs, read_agent_steps
from formation.logs.log_reader import LOG_SUFFIXES, read_logs
from formation.logs.log_summary import FlightLog, LogError
from formation.logs.vehicle_series import VehicleSeries
from formation.results.metrics import compute_metrics
from formation.results.record import RunRecord, priority_ranks
from formation.results.truth import TruthSummary
from formation.scenario import Scenario, ScenarioError, load_scenario, scenario_path
from mission.geodetic import GeodeticOrigin, ned_from_geodetic
from sim.truth import TruthMonitor

__all__ = ["collect_logs", "report", "inputs_of", "scenario_for"]

_FINE_HZ = 100.0


def collect_logs(paths: list[Path]) -> tuple[dict[int, VehicleSeries], list[FlightLog]]:
    """The vehicles with positions in any number of logs of any format, by system id, and each log read."""
    vehicles, logs = read_logs(paths)
    return {s: v for s, v in vehicles.items() if v.position}, logs


def _interp(samples: list, t_s: np.ndarray, column: int = 1) -> np.ndarray:
    """Column ``column`` of the (time, ...) ``samples`` at ``t_s``: exact where a sample is there, else linear."""
    a = np.asarray(samples, dtype=float)
    return np.interp(t_s, a[:, 0], a[:, column])


def _held(samples: list, t_s: np.ndarray) -> np.ndarray:
    """The last value at or before each of ``t_s`` (NaN before the first)."""
    out = np.full(len(t_s), np.nan)
    if not samples:
        return out
    a = np.asarray(samples, dtype=float)
    idx = np.searchsorted(a[:, 0], t_s, side="right") - 1
    ok = idx >= 0
    out[ok] = a[idx[ok], 1]
    return out


def _hermite(p0, v0, p1, v1, dt, n):
    """``n`` points of the cubic Hermite path from (p0, v0) to (p1, v1) over ``dt`` seconds, ends included."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * p0 + h10 * dt * v0 + h01 * p1 + h11 * dt * v1


def _vehicle_ids(logs: dict[int, VehicleSeries], scenario: Scenario | None) -> list[int]:
    """The system ids of the vehicles in the logs; LogError for none, ScenarioError if the scenario has another count."""
    if not logs:
        raise LogError("no vehicle in the logs: no system logged a position")
    ids = list(logs)
    if scenario is not None and len(ids) != scenario.vehicles:
        raise ScenarioError(f"the logs hold {len(ids)} vehicles (system ids {ids}) but {scenario.name} has "
                            f"{scenario.vehicles}")
    return ids


def _control_times(logs: dict[int, VehicleSeries], scenario: Scenario | None, ts: float) -> tuple[np.ndarray, float]:
    """The control steps every vehicle's positions cover (s, on the vehicles' clock), and the first time all are logged.

    With a scenario the steps are those of the scenario's clock (k * Ts from 0, at most its
    steps); without, they start at that first common time. LogError if not one step is covered.
    """
    first = max(v.position[0][0] for v in logs.values())  # every vehicle is in the logs from here
    last = min(v.position[-1][0] for v in logs.values())
    start = 0.0 if scenario is not None else first
    k0 = int(math.ceil((first - start) / ts - 1e-9))
    k1 = int(math.floor((last - start) / ts + 1e-9))
    if scenario is not None:
        k1 = min(k1, scenario.steps - 1)
    if k1 < k0:
        raise LogError("the logs cover less than one control step")
    return start + np.arange(k0, k1 + 1) * ts, first


def _origin_of_logs(logs: dict[int, VehicleSeries], ids: list[int]) -> GeodeticOrigin:
    """The NED origin of logs flown without a scenario: a vehicle's home if any, else the first vehicle's first fix."""
    home = next((v.home for v in logs.values() if v.home is not None), None)
    return GeodeticOrigin(*home) if home else GeodeticOrigin(*logs[ids[0]].position[0][1:4])


def _vehicle_states(v: VehicleSeries, t_s: np.ndarray, origin: GeodeticOrigin) -> tuple[np.ndarray, np.ndarray]:
    """One vehicle's states (north_m, east_m, psi_rad, v_m_s, roll_rad) and NE velocities (m/s) at ``t_s``.

    Without velocities they are the positions' rate of change; without attitudes the heading is
    the course of the velocity and the roll is 0.
    """
    north, east, _ = ned_from_geodetic(origin, _interp(v.position, t_s, 1), _interp(v.position, t_s, 2), 0.0)
    if v.velocity:
        vn, ve = _interp(v.velocity, t_s, 1), _interp(v.velocity, t_s, 2)
    else:
        p = np.asarray(v.position, dtype=float)
        pn, pe, _ = ned_from_geodetic(origin, p[:, 1], p[:, 2], 0.0)
        vn = np.interp(t_s, p[:, 0], np.gradient(pn, p[:, 0])) if len(p) > 1 else np.zeros(len(t_s))
        ve = np.interp(t_s, p[:, 0], np.gradient(pe, p[:, 0])) if len(p) > 1 else np.zeros(len(t_s))
    if v.attitude:  # unwrap the samples first: interpolating across +-pi would swing through 0
        a = np.asarray(v.attitude, dtype=float)
        yaw = np.interp(t_s, a[:, 0], np.unwrap(a[:, 3]))
        roll = np.interp(t_s, a[:, 0], a[:, 1])
    else:
        yaw, roll = np.unwrap(np.arctan2(ve, vn)), np.zeros(len(t_s))
    return np.column_stack([north, east, yaw, np.hypot(vn, ve), roll]), np.column_stack([vn, ve])


def _flown(logs: dict[int, VehicleSeries], ids: list[int], t_s: np.ndarray,
           origin: GeodeticOrigin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States (K, V, 5), NE velocities (K, V, 2) and commands (K, V, 2, NaN where unknown) of every vehicle at ``t_s``."""
    steps, nv = len(t_s), len(ids)
    state = np.zeros((steps, nv, 5))
    velocity = np.zeros((steps, nv, 2))
    command = np.full((steps, nv, 2), np.nan)
    for v, sysid in enumerate(ids):
        state[:, v], velocity[:, v] = _vehicle_states(logs[sysid], t_s, origin)
        command[:, v, 0] = _held(logs[sysid].airspeed_command, t_s)
        command[:, v, 1] = _held(logs[sysid].roll_command, t_s)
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


def _replay_metrics(record: RunRecord, summary: TruthSummary, scenario: Scenario | None, source: str) -> dict:
    """metrics.json of a replay; without a scenario (``scenario`` is then ``source``), everything measured against
    slots or limits is None."""
    if scenario is not None:
        return compute_metrics(record, summary, scenario=scenario.name, plant=scenario.plant_spec, transport="replay",
                               seed=scenario.seed, limits=scenario.nmpc.limits, solver_name="none", wall_time_s=0.0)
    from controller.settings import CommandLimits

    metrics = compute_metrics(record, summary, scenario=source, plant="unknown", transport="replay", seed=0,
                              limits=CommandLimits(), solver_name="none", wall_time_s=0.0)
    for key in ("rendezvous_time_s", "formation_error_rms_m", "formation_error_max_m",
                "formation_error_max_settled_m", "command_violations"):
        metrics[key] = None
    for pv in metrics["per_vehicle"]:
        pv.update(rendezvous_time_s=None, error_rms_m=None, error_max_m=None)
    return metrics


def _solver_facts(record: RunRecord, logged: np.ndarray, name: str | None) -> dict:
    """The metrics' solver block from the steps the agents logged (all None when they logged none)."""
    if not logged.any():
        return {"name": None, "solves": None, "failures": None, "median_ms": None, "p99_ms": None, "max_ms": None}
    solve = record.solve_time_ms[logged]
    solve = solve[np.isfinite(solve)]
    statuses, counts = np.unique(np.asarray(record.solver_status[logged], dtype=str), return_counts=True)
    return {"name": name, "solves": int(logged.sum()), "failures": int((~record.solver_ok[logged]).sum()),
            "median_ms": float(np.median(solve)) if solve.size else None,
            "p99_ms": float(np.percentile(solve, 99)) if solve.size else None,
            "max_ms": float(solve.max()) if solve.size else None,
            "status_counts": {str(n): int(c) for n, c in zip(statuses, counts) if n}}


def _add_log_facts(metrics: dict, ids: list[int], logs: list[FlightLog], record: RunRecord, logged: np.ndarray,
                   agent_paths: list[str], solver_name: str | None) -> None:
    """What the agents' step logs say (else null); null the missed deadlines; add the system ids and each log's counts."""
    metrics["solver"] = _solver_facts(record, logged, solver_name)
    every_step = bool(logged.all())
    metrics["obstacle_avoidance_steps"] = int(record.obstacle_avoidance[logged].sum()) if every_step else None
    metrics["collision_avoidance_steps"] = int(record.collision_avoidance[logged].sum()) if every_step else None
    metrics["missed_deadlines"] = None
    metrics["system_ids"] = ids
    metrics["agent_logs"] = agent_paths
    metrics["logs"] = [{"path": log.summary.path, "format": log.summary.format, "messages": log.summary.messages,
                        "kinds": log.summary.kinds, "skipped": log.summary.skipped} for log in logs]
    metrics["tlogs"] = [{"path": log.summary.path, **log.summary.counts} for log in logs if log.summary.format == "tlog"]


def _agent_steps(inputs: list[Path], ids: list[int], stream: TextIO | None) -> list:
    """Each vehicle's agent step log found beside the logs (None where there is none, or it cannot be read)."""
    steps = []
    for sid in ids:
        path = find_agent_logs(inputs, [sid]).get(sid)
        try:
            steps.append(read_agent_steps(path, sid) if path is not None else None)
        except LogError as exc:  # a damaged step log costs its figures, not the report
            steps.append(None)
            if stream is not None:
                print(f"  not used: {exc}", file=stream)
    if stream is not None and any(steps):
        print(f"  agent step logs: {', '.join(str(a.path) for a in steps if a is not None)}", file=stream)
    return steps


def report(inputs: list[Path], scenario: Scenario | None, out_dir: Path, stream: TextIO | None = None,
           sample_time_s: float | None = None) -> dict:
    """Rebuild the run directory of RESULTS.md in ``out_dir`` from the logs ``inputs``; return its metrics.

    The logs may be of any format ``read_log`` reads. The control step is ``sample_time_s``, else
    the scenario's, else 0.5 s. Without a scenario, time starts when every vehicle is in the
    logs. Each log's summary line goes to ``stream`` if given. The solver and avoidance figures
    come from the agents' step logs beside the logs, if any (null otherwise; the avoidance
    counts only when every step was logged). Raises LogError for logs that cannot be read or
    hold no vehicle or no whole control step, and ScenarioError when the logs and the scenario
    have different numbers of vehicles.
    """
    from formation.results.run_dir import write_run_dir

    logs, read = collect_logs(inputs)
    if stream is not None:
        for log in read:
            print(f"  {log.line()}", file=stream)
        for v in logs.values():
            if v.no_fix:
                print(f"  system {v.system_id}: {v.no_fix} {v.position_source} before a GPS fix (lat = lon = 0) left out",
                      file=stream)
    ids = _vehicle_ids(logs, scenario)
    ts = sample_time_s or (scenario.nmpc.sample_time_s if scenario else 0.5)
    t_s, first = _control_times(logs, scenario, ts)
    origin = scenario.origin if scenario is not None else _origin_of_logs(logs, ids)
    state, velocity, command = _flown(logs, ids, t_s, origin)
    time_s = t_s - (0.0 if scenario is not None else first)
    record = _replay_record(ts, time_s, state, command, _desired_slots(scenario, time_s, len(ids)))
    agents = _agent_steps(inputs, ids, stream)
    logged = fill_agent_steps(record, np.round(t_s * 1000.0).astype(np.int64), agents)
    formats = sorted({log.summary.format for log in read})
    metrics = _replay_metrics(record, _truth_between_samples(state, velocity, scenario, ts), scenario,
                              formats[0] if len(formats) == 1 else "logs")
    _add_log_facts(metrics, ids, read, record, logged, [str(a.path) for a in agents if a is not None],
                   scenario.nmpc.solver if scenario is not None else None)
    write_run_dir(out_dir, scenario, record, metrics)
    return metrics


def inputs_of(target: list[str]) -> tuple[list[Path], Path | None]:
    """The logs named on the command line, or those of a run directory (and its metrics.json).

    A run directory's logs are the tlogs, DataFlash and ULog files in its ``tlogs/``, else in
    the directory itself. LogError for a directory without any.
    """
    if len(target) == 1 and Path(target[0]).is_dir():
        run_dir = Path(target[0])
        for folder in (run_dir / "tlogs", run_dir):
            found = sorted(p for p in folder.glob("*") if p.suffix.lower() in LOG_SUFFIXES and p.is_file())
            if found:
                break
        if not found:
            raise LogError(f"{run_dir}: no logs in it (.tlog, .bin, .ulg; looked in tlogs/ and the directory itself)")
        metrics = run_dir / "metrics.json"
        return found, metrics if metrics.is_file() else None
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
