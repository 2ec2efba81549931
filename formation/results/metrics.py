"""metrics.json of RESULTS.md, computed from what was flown (a RunRecord and the truth)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controller.settings import CommandLimits
from formation.results.record import RunRecord
from formation.results.truth import TruthSummary

__all__ = ["RENDEZVOUS_ERROR_M", "RENDEZVOUS_HOLD_S", "rendezvous_index", "command_violations", "compute_metrics",
           "format_metric", "weather_of"]

RENDEZVOUS_ERROR_M = 50.0
"""Distance error (m) under which a vehicle counts as in its slot, for the rendezvous time."""
RENDEZVOUS_HOLD_S = 10.0
"""How long (s) the errors must stay under RENDEZVOUS_ERROR_M from the rendezvous time on."""
_TOL = 1e-6
_FLOAT32_EPS = 2.0**-23  # MAVLink carries commands as float32


def rendezvous_index(within: np.ndarray, hold_steps: int) -> int | None:
    """First step from which ``within`` stays true for at least ``hold_steps`` steps (None if never)."""
    n = len(within)
    runs = np.zeros(n + 1, dtype=int)
    for k in range(n - 1, -1, -1):
        runs[k] = runs[k + 1] + 1 if within[k] else 0
    for k in range(n):
        if runs[k] >= hold_steps:
            return k
    return None


def command_violations(record: RunRecord, limits: CommandLimits, sample_time_s: float) -> int:
    """Commands outside Table 1's bounds or rate limits (the first against the command in force).

    The tolerance is 1e-6 plus float32 rounding (2^-23 of the values compared): over MAVLink a
    command is a float32, and a step of exactly the rate limit can read back 2e-5 m/s above it.
    """
    cmd = record.command
    prev = np.concatenate([record.initial_command[None], cmd[:-1]], axis=0)
    v, roll = cmd[..., 0], cmd[..., 1]
    tol = _TOL + _FLOAT32_EPS * np.abs(cmd)
    bad = (v < limits.speed_min_m_s - tol[..., 0]) | (v > limits.speed_max_m_s + tol[..., 0])
    bad |= np.abs(roll) > limits.roll_max_rad + tol[..., 1]
    rate_tol = tol + _FLOAT32_EPS * np.abs(prev)
    bad |= np.abs(cmd[..., 0] - prev[..., 0]) > limits.speed_rate_max_m_s2 * sample_time_s + rate_tol[..., 0]
    bad |= np.abs(cmd[..., 1] - prev[..., 1]) > limits.roll_rate_max_rad_s * sample_time_s + rate_tol[..., 1]
    bad |= ~np.isfinite(cmd).all(axis=-1)
    return int(bad.sum())


def format_metric(value, digits: int = 1) -> str:
    """A metric as a table shows it: ``-`` for None, a float with ``digits`` decimals, anything else as ``str``."""
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _rms_or_none(x: np.ndarray) -> float | None:
    """Root mean square of ``x``; None if it is empty."""
    return float(np.sqrt(np.mean(x**2))) if x.size else None


def _max_or_none(x: np.ndarray) -> float | None:
    """Largest value of ``x``; None if it is empty."""
    return float(x.max()) if x.size else None


def _none_if_nan(x: float) -> float | None:
    """None for None, NaN or an infinity (JSON has no such numbers); else ``x`` as a float."""
    return None if x is None or not math.isfinite(x) else float(x)


def weather_of(wind, sensors) -> dict:
    """metrics.json's ``weather`` (beyond RESULTS.md's keys): the wind and the sensors the run flew with, so that a
    windy run does not read as a still-air one. ``wind`` and ``sensors`` are ``Wind`` and ``SensorParams``."""
    return {"wind": dataclasses.asdict(wind), "sensors": dataclasses.asdict(sensors)}


def compute_metrics(record: RunRecord, truth: TruthSummary, *, scenario: str, plant: str, transport: str, seed: int,
                    limits: CommandLimits, solver_name: str, wall_time_s: float) -> dict:
    """The metrics.json dict of RESULTS.md for a flown ``record`` and what the ``truth`` monitor saw.

    Formation errors are taken from the rendezvous time on (None without a rendezvous); the
    keyword arguments are recorded as they are, except ``limits``, against which the commands
    are checked. Minimum distances with nothing measured are None.
    """
    ts = record.sample_time_s
    hold = int(round(RENDEZVOUS_HOLD_S / ts))
    err = record.distance_error_m
    k_r = rendezvous_index((err < RENDEZVOUS_ERROR_M).all(axis=1), hold)
    after = err[k_r:] if k_r is not None else np.empty((0, err.shape[1]))
    solve = record.solve_time_ms[np.isfinite(record.solve_time_ms)]
    solved = _solved(record)
    per_vehicle = []
    for v, vid in enumerate(record.vehicle_ids):
        kv = rendezvous_index(err[:, v] < RENDEZVOUS_ERROR_M, hold)
        ev = err[kv:, v] if kv is not None else np.empty(0)
        per_vehicle.append({
            "id": vid,
            "rendezvous_time_s": None if kv is None else float(record.time_s[kv]),
            "error_rms_m": _rms_or_none(ev),
            "error_max_m": _max_or_none(ev),
            "min_obstacle_clearance_m": _none_if_nan(float(truth.per_vehicle_min_clearance_m[v])),
        })
    return {
        "scenario": scenario,
        "plant": plant,
        "transport": transport,
        "seed": seed,
        "vehicles": len(record.vehicle_ids),
        "sim_time_s": float(len(record.time_s) * ts),
        "wall_time_s": float(wall_time_s),
        "rendezvous_time_s": None if k_r is None else float(record.time_s[k_r]),
        "formation_error_rms_m": _rms_or_none(after),
        "formation_error_max_m": _max_or_none(after),
        # the same after the hold window: without the arrival tail (just under 50 m) at rendezvous
        "formation_error_max_settled_m": _max_or_none(after[hold:]),
        "min_separation_m": _none_if_nan(truth.min_separation_m),
        "min_obstacle_clearance_m": _none_if_nan(truth.min_obstacle_clearance_m),
        "collisions": int(truth.collisions),
        "obstacle_incursions": int(truth.obstacle_incursions),
        "command_violations": command_violations(record, limits, ts),
        "obstacle_avoidance_steps": int(record.obstacle_avoidance.sum()),
        "collision_avoidance_steps": int(record.collision_avoidance.sum()),
        "solver": {
            "name": solver_name,
            "solves": int(solved.sum()),
            "failures": int((solved & ~record.solver_ok).sum()),
            "median_ms": float(np.median(solve)) if solve.size else None,
            "p99_ms": float(np.percentile(solve, 99)) if solve.size else None,
            "max_ms": _max_or_none(solve),
            "status_counts": _status_counts(record),
            "max_failures_in_row": _max_failures_in_row(record.solver_ok, solved),
        },
        "missed_deadlines": int(sum(truth.missed_deadlines)),
        "per_vehicle": per_vehicle,
    }


def _status_counts(record: RunRecord) -> dict[str, int]:
    """How many solves ended with each solver return status (empty when the record has no statuses)."""
    if record.solver_status is None:
        return {}
    names, counts = np.unique(np.asarray(record.solver_status, dtype=str), return_counts=True)
    return {str(n): int(c) for n, c in zip(names, counts) if n}


def _solved(record: RunRecord) -> np.ndarray:
    """(K, V) bool: the steps a vehicle solved. Every step of a record without statuses; else those with one: a
    MAVLink run's agent that was late skips a state (a newer one was waiting, ``missed_deadlines`` counts it) and
    logs no solve for it, which is neither a solve nor a failure."""
    if record.solver_status is None:
        return np.ones(record.solver_ok.shape, dtype=bool)
    return np.asarray(record.solver_status, dtype=str) != ""


def _max_failures_in_row(solver_ok: np.ndarray, solved: np.ndarray) -> int:
    """The longest run of failed solves of any one vehicle (its steps without a solve skipped)."""
    longest = 0
    for column, taken in zip(np.asarray(solver_ok, dtype=bool).T, np.asarray(solved, dtype=bool).T):
        run = 0
        for ok in column[taken]:
            run = 0 if ok else run + 1
            longest = max(longest, run)
    return longest
