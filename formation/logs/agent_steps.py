"""The agents' own step logs (``formation agent --log``, ``agent<i>.csv``): what no flight log holds.

A MAVLink run writes one per vehicle beside its tlogs: a row per control step, keyed by the
``time_boot_ms`` of the state it answered, with the solve time, the solver's outcome and the
avoidance flags (the columns are ``agent.client.AGENT_LOG_COLUMNS``). ``report`` reads them when
they lie in a log's directory or the one above it (the run directory of ``RUN_DIR/tlogs/``).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from formation.logs.log_summary import LogError
from formation.results.record import RunRecord

__all__ = ["AGENT_STEP_COLUMNS", "AgentSteps", "find_agent_logs", "read_agent_steps", "fill_agent_steps"]

AGENT_STEP_COLUMNS = ("time_boot_ms", "solve_time_ms", "solver_ok", "solver_status", "avoiding_obstacle",
                      "avoiding_collision")
"""The columns of an agent's step log that a report reads."""


@dataclass(frozen=True)
class AgentSteps:
    """One agent's step log: its rows keyed by the time_boot_ms of the state each step answered."""

    path: Path
    system_id: int
    rows: dict
    """time_boot_ms -> (solve_time_ms, solver_ok, solver_status, avoiding_obstacle, avoiding_collision)."""


def find_agent_logs(log_paths: list[Path], system_ids: list[int]) -> dict[int, Path]:
    """``agent<id>.csv`` of each system id found in a log's directory or its parent, by system id."""
    found: dict[int, Path] = {}
    folders = []
    for p in log_paths:
        for folder in (Path(p).resolve().parent, Path(p).resolve().parent.parent):
            if folder not in folders:
                folders.append(folder)
    for sid in system_ids:
        path = next((f / f"agent{sid}.csv" for f in folders if (f / f"agent{sid}.csv").is_file()), None)
        if path is not None:
            found[sid] = path
    return found


def read_agent_steps(path: Path, system_id: int) -> AgentSteps:
    """The rows of the step log ``path``; LogError for a file without the columns, or with a row that does not parse."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            missing = [c for c in AGENT_STEP_COLUMNS if c not in (reader.fieldnames or ())]
            if missing:
                raise LogError(f"{path}: not an agent step log: no column {', '.join(missing)}")
            rows = {}
            for line, row in enumerate(reader, start=2):
                try:
                    rows[int(row["time_boot_ms"])] = (float(row["solve_time_ms"]), row["solver_ok"] == "1",
                                                      row["solver_status"], row["avoiding_obstacle"] == "1",
                                                      row["avoiding_collision"] == "1")
                except (TypeError, ValueError):
                    raise LogError(f"{path}, line {line}: a step that does not parse: {row}") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return AgentSteps(Path(path), system_id, rows)


def fill_agent_steps(record: RunRecord, time_ms: np.ndarray, steps: list[AgentSteps | None]) -> np.ndarray:
    """Write each vehicle's logged solves and avoidance flags into ``record`` at the steps ``time_ms``.

    ``steps`` has one entry per vehicle of the record (None: no step log). Returns the (K, V)
    mask of the steps an agent logged; elsewhere the record is left as it was.
    """
    logged = np.zeros(record.solver_ok.shape, dtype=bool)
    if record.solver_status is None:
        record.solver_status = np.full(record.solver_ok.shape, "", dtype=object)
    for v, agent in enumerate(steps):
        if agent is None:
            continue
        for k, ms in enumerate(time_ms):
            row = agent.rows.get(int(ms))
            if row is None:
                continue
            logged[k, v] = True
            (record.solve_time_ms[k, v], record.solver_ok[k, v], record.solver_status[k, v],
             record.obstacle_avoidance[k, v], record.collision_avoidance[k, v]) = row
    return logged
