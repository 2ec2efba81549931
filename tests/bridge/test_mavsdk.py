"""MAVSDK-Python (3.x, with its mavsdk_server) flies the simulated ArduPlane over UDP and TCP (issue 13).

The world is pumped by a thread of the test: first frozen at t = 0 (telemetry published again and again, so that
the position MAVSDK reads can be compared with the plant's truth), then flying at real time.
"""

import asyncio
import math
import socket
import threading
import time
import warnings

import pytest

from formation.run.sitl import SitlOptions, build_world
from formation.scenario.loader import load_scenario
from mission.geodetic import geodetic_from_ned
from tests.bridge.bridge_harness import SCENARIOS, free_base_port

mavsdk = pytest.importorskip("mavsdk", reason="MAVSDK-Python is not installed (make test installs it)")
pytestmark = [pytest.mark.mavlink, pytest.mark.slow]
warnings.filterwarnings("ignore", category=FutureWarning)  # mavsdk 3.17 announces its rename to mavsdk-grpc


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Pump:
    """Runs the world in a thread: frozen at t = 0 until ``fly`` is set, then one 50 ms frame per 50 ms."""

    def __init__(self, world) -> None:
        self.world = world
        self.fly = threading.Event()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        next_beat = 0.0
        while not self.stop.is_set():
            self.world.poll(0.02)
            now = time.monotonic()
            if self.fly.is_set():
                self.world.step_frame()
                time.sleep(0.03)
            elif now >= next_beat:
                self.world.heartbeats()
                self.world.publish(boundary=True)
                next_beat = now + 0.2


async def _first(stream):
    async for value in stream:
        return value


async def _session(url: str, grpc_port: int, world, pump: _Pump) -> dict:
    drone = mavsdk.System(port=grpc_port)
    await drone.connect(system_address=url)
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    seen = {}
    seen["position"] = await _first(drone.telemetry.position())
    seen["attitude"] = await _first(drone.telemetry.attitude_euler())
    seen["velocity"] = await _first(drone.telemetry.velocity_ned())
    seen["mode"] = await _first(drone.telemetry.flight_mode())
    seen["armed_before"] = await _first(drone.telemetry.armed())
    await drone.action.arm()
    async for armed in drone.telemetry.armed():
        if armed:
            break
    pump.fly.set()
    await drone.offboard.set_attitude(mavsdk.offboard.Attitude(15.0, 0.0, 0.0, 0.5))
    await drone.offboard.start()
    await asyncio.sleep(3.0)
    seen["offboard_roll_deg"] = (await _first(drone.telemetry.attitude_euler())).roll_deg
    await drone.action.set_current_speed(160.0)
    await drone.offboard.stop()
    await drone.action.hold()
    await asyncio.sleep(0.5)
    seen["mode_after_hold"] = await _first(drone.telemetry.flight_mode())
    return seen


@pytest.mark.parametrize("link", ["udp", "tcp"])
def test_mavsdk_reads_arms_flies_offboard_and_holds(tmp_path, link):
    base, tcp_base = free_base_port(), free_base_port()
    scenario = load_scenario(SCENARIOS / "paper_arrow.toml").with_overrides(plant="kinematic")
    world = build_world(scenario, SitlOptions(out_dir=tmp_path / "tlogs", base_port=base, tcp_base_port=tcp_base,
                                              lockstep=False, start_when_guided=0))
    truth = world.aircraft[0].snapshot()
    pump = _Pump(world)
    url = f"udpin://0.0.0.0:{base}" if link == "udp" else f"tcpout://127.0.0.1:{tcp_base}"
    try:
        seen = asyncio.run(asyncio.wait_for(_session(url, _free_tcp_port(), world, pump), 60.0))
    finally:
        pump.stop.set()
        pump.thread.join(timeout=10)
        world.close()
    lat, lon, _ = geodetic_from_ned(scenario.origin, truth.north_m, truth.east_m)
    p = seen["position"]
    north_err = (p.latitude_deg - float(lat)) * 111_320.0
    east_err = (p.longitude_deg - float(lon)) * 111_320.0 * math.cos(math.radians(float(lat)))
    assert math.hypot(north_err, east_err) < 1.0  # within 1 m of the bridge's truth
    assert p.absolute_altitude_m == pytest.approx(truth.altitude_m, abs=1.0)
    assert seen["attitude"].yaw_deg % 360 == pytest.approx(math.degrees(truth.yaw_rad) % 360, abs=0.1)
    assert seen["velocity"].east_m_s == pytest.approx(truth.velocity_east_m_s, abs=0.05)
    assert str(seen["mode"]) == "MANUAL" and seen["armed_before"] is False
    assert world.endpoints[0].plane.armed
    assert seen["offboard_roll_deg"] == pytest.approx(15.0, abs=1.0)  # the offboard attitude, flown
    assert world.endpoints[0].plane.min_ground_speed_m_s == pytest.approx(160.0)  # set_current_speed: ground speed
    assert str(seen["mode_after_hold"]) == "HOLD"  # LOITER
