"""Free run streams from the start, before any vehicle is in GUIDED (issue 13, item 2)."""

import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavlink.connection import mavutil
from tests.bridge.bridge_harness import free_base_port

pytestmark = [pytest.mark.mavlink, pytest.mark.slow]

FORMATION = str(Path(sys.executable).parent / "formation")


def test_formation_sitl_in_free_run_streams_positions_without_guided(tmp_path):
    base = free_base_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{base}", source_system=255, source_component=190)
    sitl = subprocess.Popen([FORMATION, "sitl", "paper_arrow", "--plant", "kinematic", "--speedup", "1",
                             "--base-port", str(base), "--out", str(tmp_path / "tlogs"), "--duration", "20"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end, boot_ms = time.monotonic() + 30.0, []
        while time.monotonic() < end and len(boot_ms) < 20:
            msg = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1.0)
            if msg is not None:
                boot_ms.append(msg.time_boot_ms)
        assert len(boot_ms) >= 20, "no position stream in free run"
        assert boot_ms[-1] > boot_ms[0]  # the clock runs: not held at t = 0
    finally:
        sitl.terminate()
        sitl.wait(timeout=15)
        conn.close()
