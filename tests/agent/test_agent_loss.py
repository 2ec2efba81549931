"""An agent killed mid-flight: the run fails with its reason, or, with tolerate_agent_loss, the others fly on."""

import csv
import os
import signal
import threading
import time

import numpy as np
import pytest

from formation.run.over_mavlink import MavlinkRunOptions, RunFailure, _Process, fly_mavlink
from formation.scenario.loader import load_scenario
from tests.bridge.bridge_harness import SCENARIOS

pytestmark = [pytest.mark.mavlink, pytest.mark.slow]


def _scenario(tmp_path, duration_s):
    text = (SCENARIOS / "paper_arrow.toml").read_text(encoding="utf-8").replace("duration_s = 200.0",
                                                                                  f"duration_s = {duration_s}")
    path = tmp_path / "short.toml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def _kill_agent_2_once_flying(monkeypatch, after_s: float) -> list:
    """Capture the run's processes; SIGKILL agent 2 ``after_s`` wall seconds after it says it is flying."""
    started = []
    real_init = _Process.__init__

    def init(self, name, argv, log_path, **how):
        real_init(self, name, argv, log_path, **how)
        started.append(self)
        if name == "agent 2":
            def killer(p=self):
                end = time.monotonic() + 60
                while p.flying_s is None and time.monotonic() < end:
                    time.sleep(0.02)
                time.sleep(after_s)
                os.killpg(p.proc.pid, signal.SIGKILL)
            threading.Thread(target=killer, daemon=True).start()

    monkeypatch.setattr(_Process, "__init__", init)
    return started


def test_a_killed_agent_fails_the_run_with_its_name(tmp_path, monkeypatch):
    _kill_agent_2_once_flying(monkeypatch, 0.5)
    with pytest.raises(RunFailure, match=r"agent 2 exited with status -9"):
        fly_mavlink(_scenario(tmp_path, 60.0), tmp_path / "work")


def test_with_tolerate_agent_loss_the_others_fly_on_and_the_world_stops_waiting(tmp_path, monkeypatch):
    scenario = _scenario(tmp_path, 60.0)
    started = _kill_agent_2_once_flying(monkeypatch, 0.5)
    result = fly_mavlink(scenario, tmp_path / "work", MavlinkRunOptions(tolerate_agent_loss=True))
    assert len(result.lost_agents) == 1 and result.lost_agents[0].startswith("agent 2 (exit status -9")
    assert all(p.proc.returncode == 0 for p in started if p.name not in ("agent 2",))

    # the world waited for vehicle 2 until GUID_TIMEOUT (3 s simulated = 6 steps) had passed, then no more
    assert result.metrics["collisions"] == 0
    assert 1 <= result.truth.missed_deadlines[1] <= 7, result.truth.missed_deadlines
    assert [m for i, m in enumerate(result.truth.missed_deadlines) if i != 1] == [0, 0, 0, 0]
    assert result.record.state.shape[0] == scenario.steps  # the whole mission was flown
    moved = np.linalg.norm(result.record.state[-1, 1, :2] - result.record.state[-20, 1, :2])
    assert moved > 100.0  # vehicle 2 still flies (it loiters), its telemetry still logged
    # the others still avoid its aircraft: after its predictions timed out (3 s), a stand-in from the ADS-B traffic
    with open(tmp_path / "work" / "agent2.csv", newline="", encoding="utf-8") as f:
        died_s = float(list(csv.DictReader(f))[-1]["time_s"])
    with open(tmp_path / "work" / "agent1.csv", newline="", encoding="utf-8") as f:
        later = [r for r in csv.DictReader(f) if float(r["time_s"]) > died_s + 4.0]
    assert later and all(r["neighbours_heard"] == "4" for r in later)


def test_an_agent_restarted_with_the_same_id_rejoins(tmp_path, monkeypatch):
    """Agent 2 is killed, then started again with the same arguments: it takes its vehicle back (the world waits
    for it again) and flies it back to its slot; the run ends normally."""
    scenario = _scenario(tmp_path, 150.0)
    argvs, restarted = {}, []
    real_init = _Process.__init__

    def init(self, name, argv, log_path, **how):
        real_init(self, name, argv, log_path, **how)
        argvs[name] = argv
        if name == "agent 2":
            def kill_and_restart(p=self):
                end = time.monotonic() + 60
                while p.flying_s is None and time.monotonic() < end:
                    time.sleep(0.02)
                time.sleep(0.5)
                os.killpg(p.proc.pid, signal.SIGKILL)
                time.sleep(1.0)
                again = [a if not a.endswith("agent2.csv") else a.replace("agent2.csv", "agent2-again.csv")
                         for a in argvs["agent 2"]]
                restarted.append(_Process("agent 2 again", again, tmp_path / "agent2-again.log"))
            threading.Thread(target=kill_and_restart, daemon=True).start()

    monkeypatch.setattr(_Process, "__init__", init)
    try:
        result = fly_mavlink(scenario, tmp_path / "work", MavlinkRunOptions(tolerate_agent_loss=True))
    finally:
        for p in restarted:
            p.stop()
    assert len(result.lost_agents) == 1 and restarted
    assert restarted[0].proc.returncode == 0  # the new agent flew to the end of the mission
    with open(tmp_path / "work" / "agent2-again.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert rows and float(rows[-1]["time_s"]) >= scenario.duration_s - 1.0
    assert result.metrics["collisions"] == 0
    error_at_end = float(np.linalg.norm(result.record.state[-1, 1, :2] - result.record.desired_ne[-1, 1]))
    assert error_at_end < 100.0, error_at_end  # back near its slot
