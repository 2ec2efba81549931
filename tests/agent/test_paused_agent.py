"""An agent that was paused finds telemetry waiting and goes on, instead of declaring the link lost (issue 12, item 4)."""

import io
import socket
import time
from contextlib import contextmanager

import pytest

from agent.client import AgentConfig, _Log, _Pilot
from controller import FormationNmpc, NmpcSettings, VehicleMission
from mavlink.connection import mavutil
from mavlink.dialect import AUTOPILOT_COMPONENT, ONBOARD_COMPONENT, new_codec
from mission.geodetic import GeodeticOrigin
from mission.geometry import SlotOffset
from mission.reference import ReferenceTrajectory
from tests.bridge.bridge_harness import free_base_port

pytestmark = pytest.mark.mavlink


def _pilot(port):
    config = AgentConfig(vehicle_id=0, mavlink_url=f"udpin:127.0.0.1:{port}", origin=GeodeticOrigin(-35.0, 149.0, 500.0),
                         duration_s=10.0, telemetry_timeout_s=3.0)
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0), VehicleMission(0, SlotOffset(0, 0), ReferenceTrajectory(0, 0, 0, 150)))
    conn = mavutil.mavlink_connection(config.mavlink_url, source_system=1, source_component=ONBOARD_COMPONENT)
    return _Pilot(config, nmpc, None, conn, _Log(None), io.StringIO()), conn


@contextmanager
def _flying_pilot():
    """(pilot, the vehicle's codec, send(datagram)): an agent on a free port, and a vehicle that can write to it;
    both sockets closed afterwards."""
    port = free_base_port()
    pilot, conn = _pilot(port)
    vehicle = new_codec(1, AUTOPILOT_COMPONENT)
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        yield pilot, vehicle, lambda data: out.sendto(data, ("127.0.0.1", port))
    finally:
        out.close()
        conn.close()


def _state_frames(vehicle, t_ms: int) -> tuple[bytes, bytes]:
    """The GLOBAL_POSITION_INT and the ATTITUDE of one state at ``t_ms``, packed by the ``vehicle``'s codec."""
    return (vehicle.global_position_int_encode(t_ms, -350000000, 1490000000, 3500000, 3000000, 15000, 0, 0,
                                               9000).pack(vehicle),
            vehicle.attitude_encode(t_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(vehicle))


@pytest.mark.parametrize("waiting", [True, False])
def test_a_paused_agent_takes_in_what_waited_before_it_declares_the_link_lost(waiting):
    with _flying_pilot() as (pilot, vehicle, send):
        if waiting:  # what the vehicle sent while the agent was stopped
            for k in range(20):
                for frame in _state_frames(vehicle, 500 * k):
                    send(frame)
            time.sleep(0.2)  # on loopback
        pilot.next_step_ms = 500  # flying (before its first step an agent waits longer: the test below)
        pilot.last_state_wall = time.monotonic() - 5.0  # the pause: 5 s without reading
        outcome = pilot._keep_link()
        if waiting:
            assert outcome is None and pilot.telemetry.take_pair()[0] == 500 * 19  # the newest state is there
        else:
            assert outcome is not None and outcome.exit_code == 3


def test_an_agent_behind_its_vehicle_finds_the_newer_state_and_keeps_what_it_read_in_order():
    with _flying_pilot() as (pilot, vehicle, send):
        for k in range(5):  # five periods queued while the agent computed
            send(b"".join(_state_frames(vehicle, 500 * k)) + vehicle.wind_encode(90.0, 5.0, 0.0).pack(vehicle))
        time.sleep(0.2)  # on loopback
        assert pilot._newer_state_waiting(0)  # the state of 0 ms is stale: four newer ones wait
        kinds = [(m.get_type(), getattr(m, "time_boot_ms", None)) for m in pilot._ahead]
        assert kinds == [kind for k in range(5) for kind in (("GLOBAL_POSITION_INT", 500 * k), ("ATTITUDE", 500 * k),
                                                              ("WIND", None))]
        assert not pilot._newer_state_waiting(2000)  # the newest: nothing newer waits, nothing read is lost
        assert len(pilot._ahead) == 15


def test_a_state_read_ahead_and_not_yet_handled_keeps_the_link():
    # free run: everything waiting was read ahead (the socket is empty), and handling the traffic before the next
    # state took longer than the telemetry timeout; that state still waits in the read-ahead list
    with _flying_pilot() as (pilot, vehicle, send):
        send(b"".join(_state_frames(vehicle, 500)))
        time.sleep(0.2)  # on loopback
        assert not pilot._newer_state_waiting(500) and len(pilot._ahead) == 2  # read ahead: the socket is empty now
        pilot.next_step_ms = 500
        pilot.last_state_wall = time.monotonic() - 5.0
        assert pilot._keep_link() is None
        assert time.monotonic() - pilot.last_state_wall < 1.0 and len(pilot._ahead) == 2  # still to be handled, in order


def test_before_its_first_step_an_agent_waits_for_a_state_as_long_as_for_a_heartbeat():
    # the world holds t = 0 until the last agent is in GUIDED, and sends the vehicles in GUIDED heartbeats only
    port = free_base_port()
    pilot, conn = _pilot(port)
    try:
        pilot.last_state_wall = time.monotonic() - 5.0  # in GUIDED for 5 s, no state yet: longer than 3 s
        assert pilot.next_step_ms is None and pilot._keep_link() is None
        pilot.last_state_wall = time.monotonic() - pilot.config.heartbeat_timeout_s - 1.0
        outcome = pilot._keep_link()
        assert outcome is not None and outcome.exit_code == 3
    finally:
        conn.close()
