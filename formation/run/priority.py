"""A run's agents yield the CPU to its bridge.

The bridge's world is the serial part of a lockstep period (it flies each aircraft and sends
its state; the agents wait for it), and in free run it keeps the simulated clock for every
vehicle. Sharing the cores fairly with the agents stretched it: on 2 cores, paper_arrow's
JSBSim flight over MAVLink took 5.16-5.96 s with the agents at the bridge's priority and
4.35-5.30 s with theirs lowered (three runs each, alternated; the same flight, bit for bit).

Linux schedules each session as one group when ``sched_autogroup`` is on (Debian and Ubuntu,
for processes in the root CPU cgroup), and a process's own nice value ranks it only within its
group; so a process that leads its session lowers the group's (``/proc/self/autogroup``) as
well as its own. Its own is what ranks it where the group does not: autogroups off, the
process in a CPU cgroup of its own (a container's, where the group is kept but not used), or
in no autogroup (the file reads empty for a process whose session was never made by
``setsid``); within a group of its own it changes nothing. Raising a nice value needs no
privilege; an unprivileged process may change a group's only once per 0.1 s machine-wide, so
a refused write is tried again from a thread for a few seconds (the agents of a run start
together). Best effort: nothing here raises.
"""

from __future__ import annotations

import errno
import os
import threading
import time

__all__ = ["AGENT_NICE", "yield_cpu"]

AGENT_NICE = 10
"""The nice value of a run's agents (the bridge keeps 0)."""
_AUTOGROUP = "/proc/self/autogroup"
_RETRY_S = 0.1
_RETRY_FOR_S = 10.0


def _group_nice() -> int | None:
    """This session's group's nice value (``/proc/self/autogroup`` reads "/autogroup-N nice V"), None if unreadable."""
    try:
        with open(_AUTOGROUP, encoding="ascii") as fh:
            return int(fh.read().split()[-1])
    except (OSError, ValueError, IndexError):
        return None


def _set_group_nice(nice: int) -> bool:
    """Give this session's group the nice value ``nice`` (if it has less); False if refused for now (EAGAIN), True
    otherwise (done, or refused for good)."""
    current = _group_nice()
    if current is not None and current >= nice:
        return True
    try:
        with open(_AUTOGROUP, "w", encoding="ascii") as fh:
            fh.write(str(nice))
    except OSError as exc:
        return exc.errno != errno.EAGAIN
    return True


def _retry_group_nice(nice: int) -> None:
    until = time.monotonic() + _RETRY_FOR_S
    while time.monotonic() < until and not _set_group_nice(nice):
        time.sleep(_RETRY_S)


def yield_cpu(nice: int = AGENT_NICE) -> None:
    """Give this process (and, if it leads its session, the session's group) the nice value ``nice`` or more."""
    if nice <= 0:
        return
    try:
        current = os.getpriority(os.PRIO_PROCESS, 0)
        if current < nice:
            os.setpriority(os.PRIO_PROCESS, 0, nice)
    except OSError:
        pass
    if os.getsid(0) == os.getpid() and _group_nice() is not None and not _set_group_nice(nice):
        threading.Thread(target=_retry_group_nice, args=(nice,), name="yield-cpu", daemon=True).start()
