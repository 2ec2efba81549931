"""pymavlink's ``mavutil`` (connections: udpin, udpout, tcp, tlogs), fixed at MAVLink 2.

``mavutil`` chooses the protocol version process-wide from the environment and flips it on
the first v2 frame it sees (../shared/MAVLINK.md). This module sets MAVLink 2 before
``mavutil`` is first imported; everything of the project that opens a ``mavutil``
connection imports it from here.
"""

from __future__ import annotations

import os
import socket
import time
from contextlib import contextmanager

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402

__all__ = ["mavutil", "close_connection", "sent_together"]


def close_connection(conn, drain_s: float = 1.0) -> None:
    """Close a ``mavutil`` connection so that the last frames written reach the peer.

    A TCP socket closed with unread data in it is reset (RST), and the peer may then drop what
    it had not read yet: an agent's last command, written just before it closed, was lost that
    way about one run in three, and the bridge's lockstep world waited out its deadline for it.
    So a TCP connection is shut down for writing first (the peer reads everything, then the
    end), and what the peer still sends is read and dropped until it closes too or ``drain_s``
    passes. Other connections are just closed.
    """
    sock = getattr(conn, "port", None)
    if isinstance(sock, socket.socket) and sock.type == socket.SOCK_STREAM:
        try:
            sock.shutdown(socket.SHUT_WR)
            sock.setblocking(False)
            until = time.monotonic() + drain_s
            while time.monotonic() < until:
                try:
                    if not sock.recv(65536):
                        break  # the peer closed its side
                except (BlockingIOError, InterruptedError):
                    time.sleep(0.01)
        except OSError:
            pass  # already reset or closed: nothing more to save
    conn.close()


class _Gathered:
    """What ``MAVLink.send`` writes, kept (each frame packed, numbered and signed as usual)."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, buf) -> None:
        self.frames.append(bytes(buf))


@contextmanager
def sent_together(conn):
    """The messages a ``mavutil`` connection sends in the block leave in one write, in their order: one datagram
    over UDP (as ArduPilot's own link sends several frames at once), one write on a stream.

    The agent's two messages of a step (the airspeed, then the attitude target) were two
    datagrams, which woke the bridge's world twice a step for each vehicle. What the block
    sent is written when it ends, also when it raises.
    """
    mav = conn.mav
    real, gathered = mav.file, _Gathered()
    mav.file = gathered
    try:
        yield
    finally:
        mav.file = real
        if gathered.frames:
            real.write(b"".join(gathered.frames))
