"""sent_together: the messages a connection sends in the block leave as one datagram, in order, numbered as usual."""

import socket

import pytest

from mavlink.connection import mavutil, sent_together
from mavlink.dialect import mavlink, new_codec

pytestmark = [pytest.mark.mavlink]


def test_two_messages_leave_as_one_datagram_in_order_with_their_sequence_numbers():
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.settimeout(2.0)
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{peer.getsockname()[1]}", source_system=3, source_component=191)
    try:
        conn.mav.heartbeat_send(0, 0, 0, 0, 0)  # alone: a datagram of its own
        with sent_together(conn):
            conn.mav.command_int_send(1, 1, 0, mavlink.MAV_CMD_GUIDED_CHANGE_SPEED, 0, 0, 0, 150.0, 0, 0, 0, 0, 0)
            conn.mav.set_attitude_target_send(500, 1, 1, 0b01000111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0)
        conn.mav.heartbeat_send(0, 0, 0, 0, 0)
        datagrams = [peer.recv(65535) for _ in range(3)]
        codec = new_codec(255, 190)
        kinds = [[(m.get_type(), m.get_seq()) for m in codec.parse_buffer(d)] for d in datagrams]
        assert kinds == [[("HEARTBEAT", 0)], [("COMMAND_INT", 1), ("SET_ATTITUDE_TARGET", 2)], [("HEARTBEAT", 3)]]
        with pytest.raises(RuntimeError):
            with sent_together(conn):
                conn.mav.heartbeat_send(0, 0, 0, 0, 0)
                raise RuntimeError("sent anyway")
        assert [m.get_type() for m in codec.parse_buffer(peer.recv(65535))] == ["HEARTBEAT"]
    finally:
        conn.close()
        peer.close()
