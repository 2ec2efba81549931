"""Where a MAVLink run's processes spend their time: each one profiled (cProfile), then summed by kind of work.

A process of the run (the bridge, every agent) profiles itself when ``PROFILE_DIR_ENV`` names a
folder (``formation.cli.main`` does it) and writes ``<command>-<pid>.prof`` there when it ends.
:func:`summarise_profiles` reads them and splits each process's time into kinds of work by
the functions that did it (their own time, ``tottime``, so nothing is counted twice):

- **solves**: casadi's compiled code (the NLP solver and the model's Functions), called from
  ``controller/`` (through ``controller.bound_function``, whose own time is the evaluation: cProfile
  does not see the bound buffers' C call as a function of its own);
- **casadi set-up**: building the NLP (``controller.problem.build_problem``, cumulative);
- **MAVLink encode/decode**: pymavlink's packing, parsing and CRC, and the project's codecs;
- **world step**: the plants (``sim/``, JSBSim's own code);
- **waiting**: select, poll, sleep and socket reads (the process had nothing to do);
- **other Python**: the rest (the loops, the step's bookkeeping, numpy calls).

With ``PROFILE_CLOCK_ENV`` set to ``cpu`` the profiles count CPU time instead of wall time:
under contention (tens of agents on two cores) wall time charges each function with the other
processes' turns on the cores, and CPU time does not (waiting then shows as almost nothing).

cProfile slows Python code down (each call is timed), so the shares are a map of where the
time goes, not a benchmark: the wall times of the same run without it are in the bench's
other figures.
"""

from __future__ import annotations

import cProfile
import os
import pstats
import time
from pathlib import Path
from typing import Callable

__all__ = ["PROFILE_DIR_ENV", "PROFILE_CLOCK_ENV", "KINDS", "profiled", "summarise_profiles", "profile_table"]

PROFILE_DIR_ENV = "FORMATION_PROFILE_DIR"
PROFILE_CLOCK_ENV = "FORMATION_PROFILE_CLOCK"
KINDS = ("solves", "casadi set-up", "MAVLink encode/decode", "world step", "waiting", "other Python")
_WAITING = ("select", "poll", "sleep", "recvfrom", "recv", "accept", "epoll", "wait", "acquire")


def profiled(fn: Callable[[], int], out_dir: Path, name: str) -> int:
    """Call ``fn`` under cProfile and write its statistics to ``out_dir/<name>-<pid>.prof``, also when it raises."""
    profile = cProfile.Profile(time.process_time) if os.environ.get(PROFILE_CLOCK_ENV) == "cpu" else cProfile.Profile()
    profile.enable()
    try:
        return fn()
    finally:
        profile.disable()
        out_dir.mkdir(parents=True, exist_ok=True)
        profile.dump_stats(str(out_dir / f"{name}-{os.getpid()}.prof"))


def _kind(filename: str, function: str) -> str:
    """The kind of work of one profiled function (see the module's doc)."""
    path = filename.replace("\\", "/")
    if filename == "~":  # a builtin: named by what it is
        if any(w in function for w in _WAITING):
            return "waiting"
        if "casadi" in function or "Function_call" in function:
            return "solves"
        if "jsbsim" in function or "FGFDMExec" in function:
            return "world step"
        return "other Python"
    if "/pymavlink/" in path or path.endswith(("/mavlink/dialect.py", "/mavlink/signing.py", "/agent/prediction_message.py")):
        return "MAVLink encode/decode"
    if "/casadi/" in path or path.endswith("/controller/bound_function.py"):  # its own time is casadi's evaluation:
        return "solves"  # the bound buffers' call is a C function that cProfile does not see on its own
    if "/sim/" in path or "/jsbsim/" in path:
        return "world step"
    return "other Python"


_ROLES = {"sitl": "bridge", "agent": "agents", "agent-launcher": "agent launcher", "run": "run command"}
"""What each profiled command is in a MAVLink run (``run``: the command that starts the others and reads the tlogs)."""


def _role(path: Path) -> str:
    command = path.stem.rsplit("-", 1)[0]
    return _ROLES.get(command, command)


def summarise_profiles(profile_dir: Path) -> dict:
    """Seconds per kind of work, per role (bridge, agents summed), from the ``.prof`` files of ``profile_dir``."""
    roles: dict[str, dict] = {}
    for path in sorted(profile_dir.glob("*.prof")):
        stats = pstats.Stats(str(path))
        role = roles.setdefault(_role(path), {"processes": 0, "total_s": 0.0, **{k: 0.0 for k in KINDS}})
        role["processes"] += 1
        setup = 0.0
        for (filename, _, function), (_, _, tottime, cumtime, _) in stats.stats.items():
            role[_kind(filename, function)] += tottime
            role["total_s"] += tottime
            if function == "build_problem" and filename.replace("\\", "/").endswith("controller/problem.py"):
                setup = max(setup, cumtime)
        # build_problem's cumulative time was counted in its callees' kinds (casadi's, other Python): move it
        role["casadi set-up"] += setup
        role["other Python"] = max(role["other Python"] - setup, 0.0)
    return roles


def profile_table(roles: dict) -> str:
    """Markdown: seconds and shares per kind of work, one row per role."""
    head = "| process | " + " | ".join(KINDS) + " | total |"
    lines = [head, "| " + " | ".join(["---"] * (len(KINDS) + 2)) + " |"]
    for role, r in roles.items():
        total = r["total_s"] or 1.0
        cells = [f"{r[k]:.2f} s ({100 * r[k] / total:.0f} %)" for k in KINDS]
        lines.append(f"| {role} ({r['processes']}) | " + " | ".join(cells) + f" | {r['total_s']:.2f} s |")
    return "\n".join(lines)
