"""A vehicle's TCP server reads what a client sent before dropping it, even when writing to it has failed."""

import socket
import time

import pytest

from bridge.tcp_server import TcpServer
from mavlink.dialect import mavlink, new_codec


@pytest.mark.mavlink
def test_the_last_command_of_a_client_that_reset_is_still_read():
    """An agent writes its last command and closes with telemetry unread: the kernel resets the connection, the
    server's next write fails. The command must still come out of the next poll (it was lost one run in three)."""
    server = TcpServer(0, system_id=1)
    client = socket.create_connection(("127.0.0.1", server.port))
    try:
        deadline = time.monotonic() + 2.0
        while not server.clients and time.monotonic() < deadline:
            server.poll()
        vehicle = new_codec(1, 1)
        telemetry = vehicle.heartbeat_encode(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0)
        frame = telemetry.pack(vehicle)
        for _ in range(50):
            server.send(frame)  # the client never reads these
        agent = new_codec(2, 191)
        last = agent.command_long_encode(1, 1, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, 0, 0, 180.0, 0, 0, 0, 0, 0)
        client.sendall(last.pack(agent))
        client.close()  # unread data in it: a reset
        time.sleep(0.2)
        for _ in range(3):
            server.send(frame)  # fails on the reset connection
        parsed = []
        for parser, data in server.poll():
            parsed += parser.parse_buffer(data) or []
    finally:
        server.close()
    assert [m.get_type() for m in parsed] == ["COMMAND_LONG"]
    assert parsed[0].command == mavlink.MAV_CMD_GUIDED_CHANGE_SPEED and not server.clients
