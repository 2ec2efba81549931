"""The record a MAVLink run flew, read back from the vehicles' tlogs and the agents' step logs.

The states and the commands are read from the vehicles' tlogs at every control boundary: the
state as the vehicle sent it, the command as it received it. The desired slots, priorities and
solve times come from each agent's step log.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from agent.telemetry_state import state_from_telemetry
from formation.results.record import RunRecord, priority_ranks
from formation.run.result import RunFailure
from formation.scenario import Scenario
from mavlink.attitude import quaternion_to_euler
from mavlink.dialect import AUTOPILOT_COMPONENT, ONBOARD_COMPONENT, mavlink
from mavlink.tlog import read_tlog

__all__ = ["records_from_tlogs"]

_RUN_TYPES = {"GLOBAL_POSITION_INT", "ATTITUDE", "COMMAND_INT", "SET_ATTITUDE_TARGET"}


def _read_tlog(path: Path, system_id: int) -> list:
    """The messages of ``system_id`` that a run's record needs, in file order."""
    records, _ = read_tlog(path, _RUN_TYPES)
    return [r.message for r in records if r.message.get_srcSystem() == system_id]


def _agent_rows(path: Path) -> dict[int, dict]:
    """An agent's step log (``formation agent --log``): its CSV rows, keyed by ``time_boot_ms``."""
    rows = {}
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            rows[int(row["time_boot_ms"])] = row
    return rows


def _telemetry_at_steps(messages: list, step_ms: int) -> tuple[dict, dict, dict, dict]:
    """What one vehicle's tlog says at the control boundaries, each keyed by time_boot_ms.

    Returns the first GLOBAL_POSITION_INT and ATTITUDE its autopilot sent at each boundary, the
    roll (rad) of each SET_ATTITUDE_TARGET its agent sent, and the airspeed (m/s) the agent had
    asked for last when it sent that roll (None before its first airspeed command).
    """
    gpi, att, roll_cmd, speed_at = {}, {}, {}, {}
    airspeed = None
    for m in messages:
        kind, comp = m.get_type(), m.get_srcComponent()
        if comp == AUTOPILOT_COMPONENT and kind == "GLOBAL_POSITION_INT" and m.time_boot_ms % step_ms == 0:
            gpi.setdefault(m.time_boot_ms, m)
        elif comp == AUTOPILOT_COMPONENT and kind == "ATTITUDE" and m.time_boot_ms % step_ms == 0:
            att.setdefault(m.time_boot_ms, m)
        elif comp == ONBOARD_COMPONENT and kind == "COMMAND_INT" and m.command == mavlink.MAV_CMD_GUIDED_CHANGE_SPEED:
            airspeed = float(m.param2)
        elif comp == ONBOARD_COMPONENT and kind == "SET_ATTITUDE_TARGET":
            roll_cmd[m.time_boot_ms] = quaternion_to_euler(m.q)[0]
            speed_at[m.time_boot_ms] = airspeed
    return gpi, att, roll_cmd, speed_at


def _fill_flown(rec: RunRecord, v: int, origin, telemetry: tuple[dict, dict, dict, dict], step_ms: int) -> None:
    """Vehicle ``v``'s states and commands at every step, from ``_telemetry_at_steps``.

    A step without telemetry keeps the state of the step before; the command in force is the
    last complete one (a roll with an airspeed), NaN until there is one.
    """
    gpi, att, roll_cmd, speed_at = telemetry
    psi = None
    last_cmd = None
    for k in range(len(rec.time_s)):
        ms = k * step_ms
        if ms in gpi and ms in att:
            rec.state[k, v] = state_from_telemetry(origin, gpi[ms], att[ms], psi)
            psi = rec.state[k, v, 2]
        elif k > 0:
            rec.state[k, v] = rec.state[k - 1, v]
        if ms in roll_cmd and speed_at.get(ms) is not None:
            last_cmd = (speed_at[ms], roll_cmd[ms])
        if last_cmd is not None:
            rec.command[k, v] = last_cmd


def _fill_agent_steps(rec: RunRecord, keys: np.ndarray, v: int, rows: dict[int, dict], step_ms: int,
                      slots_ne: np.ndarray) -> None:
    """Vehicle ``v``'s desired slots, solves, avoidance flags and priority ``keys`` at every step, from its step log.

    A step the agent did not log (it was late, or dead: ``tolerate_agent_loss``) has the slot where the mission
    puts it (``slots_ne``, (steps, 2)) and keeps the key of the step before.
    """
    for k in range(len(rec.time_s)):
        row = rows.get(k * step_ms)
        if row is not None:
            rec.desired_ne[k, v] = (float(row["north_des_m"]), float(row["east_des_m"]))
            rec.solve_time_ms[k, v] = float(row["solve_time_ms"])
            rec.solver_ok[k, v] = row["solver_ok"] == "1"
            rec.solver_status[k, v] = row["solver_status"]
            rec.obstacle_avoidance[k, v] = row["avoiding_obstacle"] == "1"
            rec.collision_avoidance[k, v] = row["avoiding_collision"] == "1"
            keys[k, v] = (int(row["not_avoiding_obstacle"]), int(row["error_cm"]), v)
        else:
            rec.desired_ne[k, v] = slots_ne[k]
            if k > 0:
                keys[k, v] = keys[k - 1, v]


def _initial_command(state0: np.ndarray, limits) -> np.ndarray:
    """The command in force before the first step: the first state's airspeed and roll, clipped to the limits."""
    return limits.clip(state0[3], state0[4])


def _check_complete(rec: RunRecord) -> None:
    """RunFailure naming the first (step, vehicle) without a state, a command or a desired slot, if any."""
    missing = np.isnan(rec.state).any(axis=2) | np.isnan(rec.command).any(axis=2) | np.isnan(rec.desired_ne).any(axis=2)
    if missing.any():
        k, v = np.argwhere(missing)[0]
        raise RunFailure(f"the logs of vehicle {v + 1} have no state, command or step at t = {k * rec.sample_time_s:g} s "
                         f"({int(missing.sum())} (step, vehicle) pairs missing)")


def records_from_tlogs(scenario: Scenario, tlog_dir: Path, log_dir: Path) -> RunRecord:
    """The RunRecord of a MAVLink run: states and commands from the tlogs, the rest from the agents' logs.

    Reads ``tlog_dir/vehicle<i>.tlog`` and ``log_dir/agent<i>.csv`` for i = 1..N. Raises
    RunFailure if any step of any vehicle is left without a state, a command or a desired slot.
    """
    ts = scenario.nmpc.sample_time_s
    steps, nv = scenario.steps, scenario.vehicles
    step_ms = int(round(ts * 1000))
    rec = RunRecord.blank(ts, nv, steps, np.nan)
    keys = np.zeros((steps, nv, 3), dtype=np.int64)
    for v in range(nv):
        telemetry = _telemetry_at_steps(_read_tlog(tlog_dir / f"vehicle{v + 1}.tlog", v + 1), step_ms)
        rows = _agent_rows(log_dir / f"agent{v + 1}.csv")
        _fill_flown(rec, v, scenario.origin, telemetry, step_ms)
        _fill_agent_steps(rec, keys, v, rows, step_ms, scenario.mission(v).slot_track(rec.time_s)[:, :2])
        rec.initial_command[v] = _initial_command(rec.state[0, v], scenario.nmpc.limits)
    for k in range(steps):
        rec.priority[k] = priority_ranks([tuple(keys[k, v]) for v in range(nv)])
    _check_complete(rec)
    return rec
