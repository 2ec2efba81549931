"""SIGTERM or SIGKILL to ``formation run`` leaves nothing running (issue 12, item 5)."""

import os
import signal
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

import pytest

from formation.run.lifetime import PARENT_PID_ENV
from tests.waiting import wait_until

pytestmark = [pytest.mark.mavlink, pytest.mark.slow]

FORMATION = str(Path(sys.executable).parent / "formation")


def children_of(pid: int) -> list[int]:
    """Processes started with ``PARENT_PID_ENV`` = ``pid`` (the run's bridge and agents), still alive."""
    marker = f"{PARENT_PID_ENV}={pid}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if marker in (entry / "environ").read_bytes().split(b"\0") and b"Z" not in _state(entry):
                found.append(int(entry.name))
        except OSError:  # gone meanwhile, or not ours
            continue
    return found


def _state(entry: Path) -> bytes:
    return (entry / "stat").read_bytes().rsplit(b")", 1)[1].split()[0]


NEEDS_PROC = pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc to find the run's processes")


@contextmanager
def free_run(tmp_path):
    """A ``formation run`` over MAVLink in free run, yielded once its bridge is ready (the run says so) and its 5 agents
    are up; nothing outlives it. (Counting the processes alone was not enough: with the agents' controllers loaded
    from the compile cache in 0.015 s, the agents were up before the bridge had started, and killing it then is
    another case, "did not start".)"""
    run = subprocess.Popen([FORMATION, "run", "paper_arrow", "--transport", "mavlink", "--speedup", "1",
                            "--out", str(tmp_path / "run")], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    said: list[bytes] = []
    reader = threading.Thread(target=lambda: said.extend(iter(run.stdout.readline, b"")), daemon=True)
    reader.start()
    try:
        wait_until(lambda: any(b"agents started" in line for line in said), 60.0, interval_s=0.1,
                   what="the run saying its bridge is ready")
        wait_until(lambda: len(children_of(run.pid)) >= 6, 60.0, interval_s=0.2, what="the bridge and 5 agents")
        yield run
    finally:
        if run.poll() is None:
            run.kill()
        for pid in children_of(run.pid):
            os.kill(pid, signal.SIGKILL)


@NEEDS_PROC
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGKILL, -signal.SIGKILL)])
def test_a_signal_to_the_run_leaves_no_bridge_and_no_agent(tmp_path, sig, code):
    with free_run(tmp_path) as run:
        os.kill(run.pid, sig)
        assert run.wait(timeout=30) == code
        wait_until(lambda: not children_of(run.pid), 15.0, interval_s=0.2, what="every child gone")
    if sig == signal.SIGTERM:
        said = run.stderr.read().decode()
        assert "terminated" in said and "logs are kept in" in said


def _cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


@NEEDS_PROC
def test_a_killed_bridge_ends_the_run_with_its_reason_and_nothing_left(tmp_path):
    """Issue 12: the bridge killed mid-flight: the run says so, exits 1, and every agent is gone."""
    with free_run(tmp_path) as run:
        bridge = next(pid for pid in children_of(run.pid) if "sitl" in _cmdline(pid))
        os.kill(bridge, signal.SIGKILL)
        assert run.wait(timeout=30) == 1
        wait_until(lambda: not children_of(run.pid), 15.0, interval_s=0.2, what="every agent gone")
    said = run.stderr.read().decode()
    assert "sitl exited with status -9" in said and "logs are kept in" in said
