"""``formation sitl`` as a process: it announces its endpoints, a real ground station flies it, it stops cleanly."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.bridge.bridge_harness import SCENARIOS, free_base_port, mavutil
from tests.waiting import wait_until

pytestmark = pytest.mark.mavlink  # `formation sitl` as a process, on loopback UDP

BIN = Path(sys.executable).parent
MAVPROXY = BIN / "mavproxy.py"


def _start_sitl(tmp_path, base, *extra):
    proc = subprocess.Popen([str(BIN / "formation"), "sitl", str(SCENARIOS / "paper_arrow.toml"), "--plant", "kinematic",
                             "--base-port", str(base), "--out", str(tmp_path / "tlogs"), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if line.strip() == "ready":
            return proc, lines
    proc.kill()
    raise AssertionError(f"sitl did not get ready: {lines} {proc.stderr.read()}")


def _stop(proc, sig=signal.SIGINT):
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=20)
    return proc.returncode, out, err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sitl_announces_every_endpoint_and_stops_cleanly(tmp_path, sig):
    base = free_base_port()
    proc, lines = _start_sitl(tmp_path, base, "--speedup", "1")
    for i in range(5):
        assert any(line.startswith(f"vehicle {i + 1}: udp:127.0.0.1:{base + 10 * i} sysid {i + 1}") for line in lines)
    code, out, err = _stop(proc, sig)
    assert code == 0, err
    assert "stopped at t =" in out and "Traceback" not in err
    for i in range(5):  # the ports are free again
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", base + 10 * i))
        s.close()
    assert all((tmp_path / "tlogs" / f"vehicle{i + 1}.tlog").stat().st_size > 0 for i in range(5))


def _mavproxy_until(tmp_path, master: str, commands: str, done, what: str) -> str:
    """Run MAVProxy on ``master`` with ``--cmd=commands`` until ``done(lines)`` holds (or it exits); its output."""
    mp = subprocess.Popen([sys.executable, str(MAVPROXY), f"--master={master}", "--non-interactive", f"--cmd={commands}",
                           f"--state-basedir={tmp_path / 'mavproxy'}"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(mp.stdout), daemon=True)
    reader.start()
    try:
        wait_until(lambda: mp.poll() is not None or done(lines), 30.0, interval_s=0.1, what=what)
    finally:
        mp.send_signal(signal.SIGINT)
        try:
            mp.wait(timeout=20)
        except subprocess.TimeoutExpired:
            mp.kill()
            mp.wait()
        reader.join(timeout=5)
    return "".join(lines)


@pytest.mark.slow
@pytest.mark.skipif(not MAVPROXY.exists(), reason=f"MAVProxy is not installed at {MAVPROXY} (make test installs it)")
def test_mavproxy_sees_an_arduplane_switches_it_to_guided_and_arms_it(tmp_path):
    base = free_base_port()
    proc, _ = _start_sitl(tmp_path, base, "--speedup", "1")
    try:
        # --cmd runs before MAVProxy has seen a heartbeat, so the commands are repeated each second
        # both commands acknowledged, and heartbeats since that say GUIDED and armed (MAVProxy's own lines
        # "Mode GUIDED" and "ARMED", not the vehicle's STATUSTEXT "AP: Mode GUIDED")
        wanted = ("Got COMMAND_ACK: DO_SET_MODE: ACCEPTED", "Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED",
                  "ARMED", "Mode GUIDED")
        output = _mavproxy_until(tmp_path, f"udp:127.0.0.1:{base}", "repeat add 1 mode GUIDED; repeat add 1 arm throttle",
                                 lambda said: all(w in {line.strip() for line in said} for w in wanted),
                                 f"MAVProxy to print {wanted}")
    finally:
        code, _, err = _stop(proc)
    assert code == 0, err
    assert "Detected vehicle 1:1" in output and "Mode MANUAL" in output, output  # read as an ArduPlane
    assert "Got COMMAND_ACK: DO_SET_MODE: ACCEPTED" in output and "Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED" in output
    # the vehicle's own record: its last heartbeat says GUIDED and armed
    log = mavutil.mavlink_connection(str(tmp_path / "tlogs" / "vehicle1.tlog"))
    last = None
    while (msg := log.recv_match(type="HEARTBEAT")) is not None:
        if msg.get_srcSystem() == 1:
            last = msg
    assert last.type == mavutil.mavlink.MAV_TYPE_FIXED_WING and last.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert last.custom_mode == 15 and last.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED


@pytest.mark.slow
@pytest.mark.skipif(not MAVPROXY.exists(), reason=f"MAVProxy is not installed at {MAVPROXY} (make test installs it)")
def test_mavproxy_over_tcp_lists_the_mission(tmp_path):
    """Issue 13: users' scripts say tcp:127.0.0.1:5760, and MAVProxy's wp list asks MISSION_REQUEST_LIST."""
    base, tcp_base = free_base_port(), free_base_port()
    proc, _ = _start_sitl(tmp_path, base, "--speedup", "1", "--tcp-base-port", str(tcp_base))
    try:
        output = _mavproxy_until(tmp_path, f"tcp:127.0.0.1:{tcp_base}", "repeat add 2 wp list",
                                 lambda said: any("Saved 1 waypoints" in line for line in said),
                                 "MAVProxy to save the 1-item mission (home)")
    finally:
        code, _, err = _stop(proc)
    assert code == 0, err
    assert "Detected vehicle 1:1" in output and "Saved 1 waypoints" in output, output


@pytest.mark.slow
@pytest.mark.skipif(not MAVPROXY.exists(), reason=f"MAVProxy is not installed at {MAVPROXY} (make test installs it)")
def test_mavproxy_over_tcp_lists_and_sets_parameters(tmp_path):
    """Issue 13: MAVProxy fetches the whole parameter list over TCP and sets one, which changes the vehicle."""
    base, tcp_base = free_base_port(), free_base_port()
    proc, _ = _start_sitl(tmp_path, base, "--speedup", "1", "--tcp-base-port", str(tcp_base))
    try:
        output = _mavproxy_until(tmp_path, f"tcp:127.0.0.1:{tcp_base}",
                                 "repeat add 2 param set WP_RADIUS 120; repeat add 2 param show WP_RADIUS",
                                 lambda said: any(line.split()[:2] == ["WP_RADIUS", "120.0"] for line in said if line.strip()),
                                 "MAVProxy to show WP_RADIUS 120.0")
    finally:
        code, _, err = _stop(proc)
    assert code == 0, err
    received = [line for line in output.splitlines() if line.startswith("Received ") and line.endswith(" parameters")]
    assert received and int(received[0].split()[1]) >= 15, output  # the whole list, by the parameter protocol
