"""``formation agent-launcher``: a run's agents forked from one process that imported and built once.

Each ``formation agent`` used to start as a fresh interpreter: 0.41 s of CPU before it could
fly, 0.23 s of it importing numpy, casadi and pymavlink and 0.13 s building the controller
from the compile cache, the same in every agent. On 2 cores five agents took 1.2 s to be
flying, twenty 4.5 s. The launcher does that work once and forks each agent from it, so an
agent costs a fork and its own sockets. Each is still a process of its own (one per aircraft,
in a process group of its own, its output on its own pipe), and flies exactly as a ``formation
agent`` started from the shell: it runs the same command, handed the launcher's built
problems (``args.problem_cache``; the controllers' Functions, each called on its own memory).

In free run (``--speedup``) the agents stay in the launcher's session; in lockstep, and for
any other command, each gets a session of its own (``in_own_session``). Linux schedules each
session as one group (``sched_autogroup``, on by default in Debian and Ubuntu, for processes in the
root CPU cgroup; under a CPU-limited container or slice the cgroup decides instead) and shares the
CPU fairly between groups. With a session each, 50 agents were 50 groups against the bridge's
one: it got a 51st of the CPU while they computed and fell 5.6-27 s (simulated) behind the
clock at ``--speedup 4``. In one session the agents share one group's part and the world
keeps the clock. Lockstep needs no such thing (the world waits for the agents), and there
the agents of one group share the CPU in slices: each solve's wall time took in the others'
turns (arrow20 at 20 aircraft: median 12-13 ms against 0.5 ms, the run's wall time the same).
Either way the agents' groups yield to the bridge's (``formation.run.priority``): a free-run
agent's is the launcher's session, lowered once by the launcher; a lockstep agent lowers its own.

The protocol (``formation.run.agent_launcher`` is the other side):

* ``--slots FD,FD,...``: one inherited pipe per agent to come; slot i's agent writes its
  stdout and stderr there; ``--warm ARGV`` (JSON): an agent command line whose controller is
  built at once (else the first agent's, when it is asked for);
* stdin: one JSON line per agent, ``{"slot": i, "argv": [...]}``; a ``formation agent``
  command line is run in the forked process, anything else is executed there (``execvp``);
  end of input: no more agents;
* stdout: ``started SLOT PID`` and ``exited SLOT STATUS`` (``subprocess``' returncode:
  negative for a signal) for each; the launcher exits once its input has ended and every
  agent has exited. SIGTERM to it goes on to every agent still running.
"""

from __future__ import annotations

import gc
import json
import os
import select
import signal
import sys
import time
import traceback

from formation.run.agent_launcher import in_own_session, is_agent_command
from formation.run.lifetime import PARENT_PID_ENV, Terminated, die_with_parent, terminate_on_sigterm
from formation.run.priority import yield_cpu

__all__ = ["cmd_agent_launcher"]

_STOP_GRACE_S = 5.0
"""Seconds the agents have to end after the launcher's SIGTERM, before SIGKILL."""


def cmd_agent_launcher(args) -> int:
    """Fork the agents asked for on stdin until it ends, report them on stdout, wait for them all."""
    import agent.client  # noqa: F401  the imports every agent needs, done once
    import agent.neighbour_link  # noqa: F401
    from formation.cli.main import build_parser

    slots = [int(fd) for fd in args.slots.split(",")] if args.slots else []
    parser = build_parser()
    problems, warmed = None, False
    if args.warm:  # the controller built before the first agent is asked for
        try:
            warm = [str(a) for a in json.loads(args.warm)]
        except (ValueError, TypeError):
            warm = []
        if is_agent_command(warm):
            problems, warmed = _built_problems(parser, warm), True
    running: dict[int, int] = {}  # pid -> slot
    pending = b""
    reading = True
    try:
        while reading or running:
            if reading:
                ready, _, _ = select.select([0], [], [], 0.05)
                if ready:
                    chunk = os.read(0, 65536)
                    reading = bool(chunk)
                    pending += chunk
                    while b"\n" in pending:
                        line, pending = pending.split(b"\n", 1)
                        try:
                            request = json.loads(line)
                            slot, argv = int(request["slot"]), [str(a) for a in request["argv"]]
                            if not (0 <= slot < len(slots) and argv):
                                raise ValueError(f"slot {slot} of {len(slots)}, argv {argv}")
                        except (ValueError, KeyError, TypeError) as exc:  # the run writes these lines; say so, go on
                            print(f"agent-launcher: refused request {line[:200]!r}: {exc}", file=sys.stderr, flush=True)
                            continue
                        if not warmed and is_agent_command(argv):  # once: the first agent's problems
                            problems, warmed = _built_problems(parser, argv), True
                        pid = _fork(slots, slot, argv, parser, problems)
                        running[pid] = slot
                        _report("started", slot, pid)
                    if not reading:
                        _close(slots)  # the slots never asked for
                _reap(running, block=False)
            else:
                _reap(running, block=True)
    except Terminated:
        _stop(running)
        return 143
    return 0


def _built_problems(parser, argv: list[str]):
    """The problems of the first agent, built; None if its command line is refused (the agent itself will say why)."""
    from formation.cli.mavlink_commands import agent_problems

    try:
        return agent_problems(parser.parse_args(argv[1:]))
    except (SystemExit, Exception):  # noqa: BLE001  the agent reports its own error in its own output
        return None


def _fork(slots: list[int], slot: int, argv: list[str], parser, problems) -> int:
    """Fork the agent of ``slot``; returns its pid (in the child: runs ``argv``, never returns)."""
    sys.stdout.flush()
    sys.stderr.flush()
    # Every object the launcher holds (modules, the controllers' problems) goes to the collector's permanent
    # generation before the fork: a child's first collections would otherwise walk all of them, writing to each
    # one's header, and copy the pages it shares with the launcher. That made each agent's first step with
    # neighbours cost 8.5 ms of CPU instead of 4.5 (100 aircraft: 839 ms summed, the last answer 0.7 s after the
    # state): four 30 s free runs of 100 at speedup 1 missed 23-77 deadlines (the 73 late answers of the one looked
    # at all at that step); frozen, three missed none.
    gc.freeze()
    if not in_own_session(argv):  # a free-run agent: in this session's group, which yields to the bridge
        yield_cpu()
    pid = os.fork()
    if pid:
        os.close(slots[slot])  # the agent holds its end now
        if not in_own_session(argv):  # its group exists before its pid is reported (a killpg may follow at once)
            try:
                os.setpgid(pid, pid)
            except OSError:  # it did so itself already, or has gone
                pass
        return pid
    status = 1
    try:
        if in_own_session(argv):
            os.setsid()
        else:
            os.setpgid(0, 0)  # a process group of its own (signals), in the launcher's session
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(slots[slot], 1)
        os.dup2(slots[slot], 2)
        for fd in {null, *slots}:
            try:
                os.close(fd)
            except OSError:  # a slot the launcher has closed already
                pass
        os.environ[PARENT_PID_ENV] = str(os.getppid())  # dies with the launcher, as the launcher with the run
        if not is_agent_command(argv):
            os.execvp(argv[0], argv)
        from formation.cli.main import run_command

        terminate_on_sigterm()
        die_with_parent()
        args = parser.parse_args(argv[1:])
        args.problem_cache = problems
        status = run_command(args)
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else 1
    except Terminated:
        status = 143
    except BaseException:  # noqa: BLE001  reported in the agent's own output
        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(status)


def _report(kind: str, slot: int, value: int) -> None:
    print(f"{kind} {slot} {value}", flush=True)


def _reap(running: dict[int, int], block: bool) -> None:
    """Report the agents that have exited (with ``block``, wait for one)."""
    while running:
        pid, status = os.waitpid(-1, 0 if block else os.WNOHANG)
        if pid == 0:
            return
        slot = running.pop(pid, None)
        if slot is not None:
            _report("exited", slot, os.waitstatus_to_exitcode(status))
        block = False


def _close(slots: list[int]) -> None:
    for fd in slots:
        try:
            os.close(fd)
        except OSError:
            pass


def _stop(running: dict[int, int]) -> None:
    """SIGTERM to every agent still running, SIGKILL after ``_STOP_GRACE_S``; each reported."""
    for pid in running:
        try:
            os.killpg(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    end = time.monotonic() + _STOP_GRACE_S
    while running and time.monotonic() < end:
        _reap(running, block=False)
        time.sleep(0.02)
    for pid in list(running):
        try:
            os.killpg(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    _reap(running, block=True)
