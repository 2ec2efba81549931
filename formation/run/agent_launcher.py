"""The run's side of ``formation agent-launcher``: agents forked from one warmed-up process, seen as processes.

``AgentLauncher(slots, log_path, warm)`` starts the launcher at once, so that it imports and
builds the controller of the agent command line ``warm`` while the bridge starts;
``launch(argv)`` asks it for one agent and returns a ``ForkedProcess``, which
offers what a run uses of ``subprocess.Popen``: ``pid`` (the agent leads its own process
group), ``poll``, ``wait``, ``returncode`` and ``stdout`` (the agent's output, text).
The protocol is in ``formation/cli/agent_launcher.py``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

from formation.run.lifetime import PARENT_PID_ENV

__all__ = ["AgentLauncher", "ForkedProcess", "LAUNCHER_LOST", "is_agent_command", "in_own_session"]

LAUNCHER_LOST = 1
"""The status of an agent whose exit the launcher did not report (the launcher itself ended first)."""
_PID_WAIT_S = 30.0


def is_agent_command(argv: list[str]) -> bool:
    """Whether ``argv`` is a ``formation agent`` command line (which the launcher runs in the forked process)."""
    return len(argv) >= 2 and Path(argv[0]).name == "formation" and argv[1] == "agent"


def in_own_session(argv: list[str]) -> bool:
    """Whether a child of the run or of the launcher running ``argv`` gets a session of its own: all but a free-run
    agent (``formation.cli.agent_launcher``'s doc has why)."""
    free_run = any(a == "--speedup" or a.startswith("--speedup=") for a in argv)
    return not (is_agent_command(argv) and free_run)


class ForkedProcess:
    """One agent the launcher forked (or is about to): a ``subprocess.Popen`` for the run's purposes."""

    def __init__(self, stdout_fd: int, argv: list[str]) -> None:
        self.args = argv
        self.stdout = os.fdopen(stdout_fd, "r", encoding="utf-8", errors="replace")
        self.returncode: int | None = None
        self._pid: int | None = None
        self._started = threading.Event()
        self._exited = threading.Event()

    @property
    def pid(self) -> int:
        """The agent's pid, which is also its process group's (ProcessLookupError if it never started)."""
        self._started.wait(_PID_WAIT_S)
        if self._pid is None:
            raise ProcessLookupError(f"the agent launcher never started {self.args[:2]}")
        return self._pid

    def poll(self) -> int | None:
        """The exit status once the agent has exited, else None."""
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """The exit status, waiting up to ``timeout`` s for it (``subprocess.TimeoutExpired`` after that)."""
        if not self._exited.wait(timeout):
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def _started_as(self, pid: int) -> None:
        self._pid = pid
        self._started.set()

    def _exited_with(self, status: int) -> None:
        if self.returncode is None:
            self.returncode = status
        self._started.set()
        self._exited.set()


class AgentLauncher:
    """A ``formation agent-launcher`` process with ``slots`` agents to come; its own output goes to ``log_path``."""

    def __init__(self, slots: int, log_path: Path, warm: list[str] | None = None) -> None:
        """``warm``: an agent's command line whose controller the launcher builds at once, before any is asked for
        (while the bridge starts)."""
        pipes = [os.pipe() for _ in range(slots)]
        self._log = open(log_path, "w", encoding="utf-8")
        try:
            self.proc = subprocess.Popen(
                [str(Path(sys.executable).parent / "formation"), "agent-launcher",
                 "--slots", ",".join(str(w) for _, w in pipes), *(["--warm", json.dumps(warm)] if warm else [])],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._log, text=True, pass_fds=[w for _, w in pipes],
                env={**os.environ, "PYTHONUNBUFFERED": "1", PARENT_PID_ENV: str(os.getpid())}, start_new_session=True)
        finally:
            for _, w in pipes:
                os.close(w)
        self._slots = [r for r, _ in pipes]
        self.agents: list[ForkedProcess] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def launch(self, argv: list[str]) -> ForkedProcess:
        """Ask for the agent ``argv`` in the next slot; ValueError when every slot is taken."""
        if len(self.agents) == len(self._slots):
            raise ValueError(f"the agent launcher has {len(self._slots)} slots, all taken")
        agent = ForkedProcess(self._slots[len(self.agents)], argv)
        self.agents.append(agent)
        try:
            self.proc.stdin.write(json.dumps({"slot": len(self.agents) - 1, "argv": argv}) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, ValueError):  # the launcher is gone: the agent never starts
            agent._exited_with(LAUNCHER_LOST)
        return agent

    def close_input(self) -> None:
        """No more agents: the launcher exits once those launched have."""
        try:
            self.proc.stdin.close()
        except BrokenPipeError:
            pass

    def _read(self) -> None:
        """The launcher's reports, until it ends; then every agent not reported has ended (``LAUNCHER_LOST``)."""
        for line in self.proc.stdout:
            words = line.split()
            if len(words) == 3 and words[0] in ("started", "exited") and words[1].isdigit():
                slot, value = int(words[1]), int(words[2])
                if slot < len(self.agents):
                    (self.agents[slot]._started_as if words[0] == "started" else self.agents[slot]._exited_with)(value)
                    continue
            self._log.write(line)
        for agent in self.agents:
            agent._exited_with(LAUNCHER_LOST)

    def stop(self) -> None:
        """End the launcher (its agents have been stopped by now): SIGTERM, SIGKILL after 5 s; close what is left."""
        self.close_input()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(self.proc.pid, sig)
                    self.proc.wait(timeout=5)
                    break
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    continue
        self._reader.join(timeout=5)
        for fd in self._slots[len(self.agents):]:  # slots never launched
            os.close(fd)
        self._log.close()
