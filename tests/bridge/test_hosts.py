"""Bridge and agents on different hosts: every address configurable, shown with distinct loopback addresses."""

import socket

import pytest
from pymavlink import mavutil

from formation.run.sitl import SitlOptions, build_world
from formation.scenario.loader import load_scenario
from tests.bridge.bridge_harness import SCENARIOS, free_base_port

pytestmark = pytest.mark.mavlink


def _loopback_alias_works(address: str) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((address, 0))
        except OSError:
            return False
    return True


def test_vehicle_sends_to_the_out_host_from_its_bind_host_and_answers_there(tmp_path):
    """The vehicles bound on 127.0.0.3, sending to an agent host 127.0.0.2: the client hears them from 127.0.0.3,
    and its SET_MODE is answered."""
    if not (_loopback_alias_works("127.0.0.2") and _loopback_alias_works("127.0.0.3")):
        pytest.skip("this machine's loopback does not take 127.0.0.2/127.0.0.3")
    base = free_base_port()
    scenario = load_scenario(SCENARIOS / "paper_arrow.toml")
    world = build_world(scenario, SitlOptions(out_dir=tmp_path / "tlogs", base_port=base, out_host="127.0.0.2",
                                              bind_host="127.0.0.3", start_when_guided=0))
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.2:{base}", source_system=255, source_component=190)
    try:
        world.heartbeats()
        heartbeat = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert heartbeat is not None and heartbeat.get_srcSystem() == 1
        assert conn.port.getsockname()[0] == "127.0.0.2"
        assert {addr[0] for addr in conn.clients} == {"127.0.0.3"}  # sent from the bind host
        conn.mav.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 15)
        for _ in range(50):
            world.poll(0.05)
            if world.endpoints[0].plane.guided:
                break
        assert world.endpoints[0].plane.guided
    finally:
        conn.close()
        world.close()


def test_a_host_that_is_not_an_address_is_refused(tmp_path):
    with pytest.raises(ValueError, match="out-host must be an IPv4 address"):
        SitlOptions(out_dir=tmp_path, out_host="not a host")
