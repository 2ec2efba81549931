"""A vehicle's TCP server, as ArduPilot SITL's SERIAL0 on 5760 + 10 i: several clients, one byte stream each.

MAVLink over TCP is a byte stream: a frame may arrive in pieces, so every client has its own
parser (a codec of the vehicle's dialect, signed like the vehicle when it signs). What the
vehicle sends goes to every client; a client that cannot keep up (its socket buffer full) or
that went away is dropped, and the vehicle flies on. A client is dropped only after what it
sent has been read: an agent writes its last command and closes at once, and the next write
to it fails (the client reset the connection, its unread telemetry still in it). Dropping it
then lost that last command, and the lockstep world waited out its deadline for it.
"""

from __future__ import annotations

import socket

from mavlink.dialect import mavlink, new_codec
from mavlink.signing import enable_signing

__all__ = ["TcpServer", "MAX_CLIENTS"]

MAX_CLIENTS = 8
"""Clients a vehicle serves at once; more are refused at accept."""


class TcpServer:
    """Listening on ``host:port``; ``poll`` accepts and reads, ``send`` writes to every client."""

    def __init__(self, port: int, *, system_id: int, host: str = "127.0.0.1", signing_key: bytes | None = None) -> None:
        self.system_id = system_id
        self.signing_key = signing_key
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise OSError(f"vehicle {system_id}: cannot listen on tcp {host}:{port}: {exc.strerror}") from None
        self.sock.listen(MAX_CLIENTS)
        self.sock.setblocking(False)
        self.clients: dict[socket.socket, "mavlink.MAVLink"] = {}
        self._closing: set[socket.socket] = set()  # writes failed: read what is left, then drop
        self.dropped = 0
        """Clients dropped: gone away, or too slow to take what the vehicle sends."""

    @property
    def port(self) -> int:
        """The port listened on."""
        return self.sock.getsockname()[1]

    def poll(self) -> list[tuple["mavlink.MAVLink", bytes]]:
        """Accept new clients, read what each sent; (that client's parser, bytes) per read."""
        while len(self.clients) < MAX_CLIENTS:
            try:
                conn, _ = self.sock.accept()
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            parser = new_codec(self.system_id, 1)
            if self.signing_key is not None:
                enable_signing(parser, self.signing_key)
            self.clients[conn] = parser
        out = []
        for conn, parser in list(self.clients.items()):
            while True:
                try:
                    data = conn.recv(65536)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    data = b""
                if not data:  # closed by the client
                    self._drop(conn)
                    break
                out.append((parser, data))
            if conn in self._closing:
                self._drop(conn)
        return out

    def send(self, frame: bytes) -> None:
        """Write ``frame`` to every client; one whose buffer is full or that is gone is written no more, and dropped
        at the next ``poll``, once what it sent has been read."""
        for conn in list(self.clients):
            if conn in self._closing:
                continue
            try:
                sent = conn.send(frame)
            except (BlockingIOError, InterruptedError):
                sent = 0
            except OSError:
                sent = -1
            if sent != len(frame):  # a part-written frame would corrupt the stream: the client is dropped
                self._closing.add(conn)

    def _drop(self, conn: socket.socket) -> None:
        self.clients.pop(conn, None)
        self._closing.discard(conn)
        self.dropped += 1
        try:
            conn.close()
        except OSError:
            pass

    def close(self) -> None:
        """Close every client and the listening socket."""
        for conn in list(self.clients):
            self.clients.pop(conn)
            conn.close()
        self._closing.clear()
        self.sock.close()
