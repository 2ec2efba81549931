"""``formation agent-launcher``: agents forked from one process, each reported with its own output and status."""

import gc
import os
import signal
import sys
import time

import pytest

from formation.run.agent_launcher import AgentLauncher, in_own_session
from tests.bridge.bridge_harness import free_base_port
from tests.paths import SCENARIOS

pytestmark = [pytest.mark.mavlink]

FORMATION = os.path.join(os.path.dirname(sys.executable), "formation")


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the launcher forks")
def test_each_forked_process_has_its_output_status_and_process_group(tmp_path):
    launcher = AgentLauncher(3, tmp_path / "launcher.log")
    try:
        launcher.proc.stdin.write('not json\n{"slot": 7, "argv": ["true"]}\n')  # refused, said in its log; it goes on
        launcher.proc.stdin.flush()
        refused = launcher.launch([FORMATION, "agent", str(SCENARIOS / "paper_arrow.toml"), "--vehicle", "9",
                                   "--mavlink", "udpin:127.0.0.1:1"])  # run in the fork: refused, as from the shell
        other = launcher.launch([sys.executable, "-c",
                                 "import os, sys; print('pgid', os.getpgid(0), 'sid', os.getsid(0)); sys.exit(7)"])
        sleeper = launcher.launch([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"])
        launcher.close_input()
        assert refused.wait(timeout=30) == 2
        assert "--vehicle must be 1..5" in refused.stdout.read()
        assert other.wait(timeout=30) == 7
        assert other.stdout.read().split() == ["pgid", str(other.pid), "sid", str(other.pid)]  # a session of its own
        assert sleeper.stdout.readline().strip() == "up" and sleeper.poll() is None
        os.killpg(sleeper.pid, signal.SIGKILL)
        assert sleeper.wait(timeout=10) == -signal.SIGKILL
        with pytest.raises(ValueError, match="all taken"):
            launcher.launch([sys.executable, "-c", "pass"])
        launcher.proc.wait(timeout=10)  # input closed, every process reported: the launcher ends by itself
        assert launcher.proc.returncode == 0
    finally:
        launcher.stop()
    assert (tmp_path / "launcher.log").read_text().count("refused request") == 2


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the launcher forks")
def test_sigterm_to_the_launcher_ends_what_it_forked(tmp_path):
    launcher = AgentLauncher(1, tmp_path / "launcher.log")
    try:
        sleeper = launcher.launch([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"])
        assert sleeper.stdout.readline().strip() == "up"
        start = time.monotonic()
        launcher.proc.send_signal(signal.SIGTERM)
        assert sleeper.wait(timeout=10) == -signal.SIGTERM
        assert launcher.proc.wait(timeout=10) == 143 and time.monotonic() - start < 5
        with pytest.raises(ProcessLookupError):
            os.killpg(sleeper.pid, 0)
    finally:
        launcher.stop()


def test_free_run_agents_share_the_launchers_session_and_the_others_get_their_own():
    agent = [FORMATION, "agent", str(SCENARIOS / "paper_arrow.toml"), "--vehicle", "1"]
    assert in_own_session(agent)  # lockstep: the world waits for it
    assert not in_own_session([*agent, "--speedup", "4"])  # free run: one scheduling group with the other agents
    assert not in_own_session([*agent, "--speedup=4"])
    assert in_own_session([sys.executable, "-c", "pass", "--speedup", "4"])  # not an agent


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the launcher forks")
def test_a_forked_free_run_agent_is_a_group_of_its_own_in_the_launchers_session(tmp_path):
    port, exchange = free_base_port(), free_base_port() + 5  # nothing answers: the agent waits for a heartbeat
    launcher = AgentLauncher(1, tmp_path / "launcher.log")
    try:
        agent = launcher.launch([FORMATION, "agent", str(SCENARIOS / "paper_arrow.toml"), "--vehicle", "1",
                                 "--mavlink", f"udpin:127.0.0.1:{port}", "--exchange-port", str(exchange),
                                 "--speedup", "4"])
        assert os.getpgid(agent.pid) == agent.pid  # a group of its own (killpg)
        assert os.getsid(agent.pid) == os.getsid(launcher.proc.pid)
        os.killpg(agent.pid, signal.SIGKILL)
        assert agent.wait(timeout=10) == -signal.SIGKILL
        launcher.close_input()
    finally:
        launcher.stop()


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the launcher forks")
def test_a_forked_agent_finds_what_the_launcher_held_frozen(tmp_path, monkeypatch):
    """The launcher freezes its objects before each fork, so that a child's collections do not walk them (and copy
    the pages it shares with the launcher): the child runs its agent with them in the permanent generation."""
    import importlib

    from formation.cli.agent_launcher import _fork
    from formation.cli.main import build_parser

    seen = tmp_path / "frozen.txt"

    def agent(args) -> int:  # in the child, in place of the agent's flight
        seen.write_text(str(gc.get_freeze_count()), encoding="utf-8")
        return 0

    monkeypatch.setattr(importlib.import_module("formation.cli.main"), "run_command", agent)
    read_end, write_end = os.pipe()
    before = gc.get_freeze_count()
    try:
        pid = _fork([write_end], 0, [FORMATION, "agent", str(SCENARIOS / "paper_arrow.toml"), "--vehicle", "1",
                                     "--mavlink", "udpin:127.0.0.1:1"], build_parser(), None)
        _, status = os.waitpid(pid, 0)
        output = os.read(read_end, 65536).decode(errors="replace") if status else ""
    finally:
        os.close(read_end)
        gc.unfreeze()  # this test process's objects, frozen by the fork, back to the collector
    assert os.waitstatus_to_exitcode(status) == 0, output
    assert int(seen.read_text(encoding="utf-8")) > max(before, 10_000)  # the launcher's objects, all of them


def test_an_agent_waits_for_its_vehicles_heartbeat_as_long_as_it_is_told(tmp_path):
    # a run starts its agents with the bridge and tells them to wait as long as it waits for the bridge
    import subprocess

    port, exchange = free_base_port(), free_base_port() + 5  # nothing answers
    start = time.monotonic()
    done = subprocess.run([FORMATION, "agent", str(SCENARIOS / "paper_arrow.toml"), "--vehicle", "1",
                           "--mavlink", f"udpin:127.0.0.1:{port}", "--exchange-port", str(exchange),
                           "--heartbeat-timeout", "1.5"], capture_output=True, text=True, timeout=60)
    waited = time.monotonic() - start
    assert done.returncode == 4 and "no heartbeat from system 1" in done.stdout and "in 1.5 s" in done.stdout
    assert 1.5 <= waited < 20.0
