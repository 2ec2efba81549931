"""close_connection: an agent's TCP connection ends in order (its last frames, then the end), not in a reset."""

import socket
import time

import pytest

from mavlink.connection import close_connection, mavutil


def _how_it_ends(close) -> tuple[int, str]:
    """(bytes the peer read, "eof" or "reset") when a client that left telemetry unread writes one frame and closes."""
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{server.getsockname()[1]}", source_system=7, autoreconnect=False)
    peer, _ = server.accept()
    try:
        peer.sendall(b"\0" * 200_000)  # telemetry the client never reads
        time.sleep(0.1)
        conn.mav.heartbeat_send(0, 0, 0, 0, 0)
        close(conn)
        peer.settimeout(2.0)
        received = 0
        try:
            while chunk := peer.recv(65536):
                received += len(chunk)
        except ConnectionResetError:
            return received, "reset"
        return received, "eof"
    finally:
        peer.close()
        server.close()


@pytest.mark.slow
@pytest.mark.mavlink
def test_close_connection_ends_in_order_after_the_last_frame():
    received, end = _how_it_ends(lambda c: close_connection(c, drain_s=2.0))
    assert received > 0 and end == "eof"


@pytest.mark.mavlink
def test_a_plain_close_with_unread_data_resets_the_connection():
    """What close_connection avoids: a peer that drops a client on a failed write loses what it had not read."""
    _, end = _how_it_ends(lambda c: c.close())
    assert end == "reset"
